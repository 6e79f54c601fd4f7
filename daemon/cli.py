"""The `gaitwatch` command line: one sub-command per module in `gaitwatch.daemon.commands`."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from types import ModuleType

# Order as in the spec's section 3; the value is the module under gaitwatch.daemon.commands.
COMMANDS: dict[str, str] = {
    "analyze": "analyze",
    "gait": "gait",
    "run": "run",
    "demo": "demo",
    "report": "report",
    "bench": "bench",
    "calibrate": "calibrate",
}

NOT_BUILT_HELP = "(not built yet)"


class CommandNotBuilt(Exception):
    """Raised when a sub-command's module does not exist yet."""


def _load(module_name: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"gaitwatch.daemon.commands.{module_name}")
    except ModuleNotFoundError as exc:
        if exc.name == f"gaitwatch.daemon.commands.{module_name}":
            return None
        raise


def build_parser() -> argparse.ArgumentParser:
    """The parser with every sub-command of the spec; unbuilt ones say so in their help."""
    parser = argparse.ArgumentParser(
        prog="gaitwatch",
        description="Markerless gait analysis from ordinary cameras (Interval Particle Filtering).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        module = _load(module_name)
        help_text = module.HELP if module is not None else NOT_BUILT_HELP
        p = sub.add_parser(name, help=help_text, description=help_text)
        if module is not None:
            module.add_arguments(p)
        p.set_defaults(_module=module, _name=name)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 2
    if args._module is None:
        print(f"gaitwatch {args._name}: this command is not built yet.", file=sys.stderr)
        return 2
    return int(args._module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
