"""Commands: each takes parsed options, runs the analyses on loaded specs and returns a
:class:`~impedtool.commands.result.CommandResult`; none prints or exits."""
