"""One module per `gaitwatch` sub-command.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int`` (the exit status). `gaitwatch.daemon.cli` finds them by
name, so adding a command never touches the others.
"""
