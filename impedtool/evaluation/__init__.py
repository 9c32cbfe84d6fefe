"""A loaded spec judged by the analyses: what the commands and `check` share."""
