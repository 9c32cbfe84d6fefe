"""The pure analyses, on typed records in SI units: no spec files, no printing."""
