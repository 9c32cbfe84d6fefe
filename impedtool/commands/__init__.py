"""Commands: each takes parsed options, runs the analyses on loaded specs and returns a
:class:`~impedtool.core.result.CommandResult`; none prints or exits."""
