"""`gaitwatch run`: the long-running daemon (cameras -> episodes -> workers -> SQLite -> API)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from types import FrameType

from gaitwatch.daemon.config import CONFIG_ENV, DEFAULT_CONFIG_PATH, ConfigError, load_config

HELP = "run the daemon: camera(s) -> episodes -> worker pool -> SQLite -> REST API"

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        metavar="FILE",
        help=f"configuration TOML (default: ${CONFIG_ENV}, else {DEFAULT_CONFIG_PATH})",
    )
    parser.add_argument(
        "--validate-config",
        action="store_true",
        help="check the configuration (and calibrations) and exit: 0 when valid",
    )


def run(args: argparse.Namespace) -> int:
    try:
        runtime = load_config(args.config)
    except ConfigError as exc:
        print("gaitwatch: invalid configuration:", file=sys.stderr)
        for line in exc.messages:
            print(f"  {line}", file=sys.stderr)
        return 2
    if args.validate_config:
        from gaitwatch.daemon.workers import tracker_config

        try:
            tracker_config(runtime.config.workers.tracker)
        except ValueError as exc:
            print(f"gaitwatch: invalid configuration:\n  {exc}", file=sys.stderr)
            return 2
        print(f"gaitwatch: configuration {runtime.path} is valid")
        return 0
    logging.getLogger().setLevel(runtime.config.logging.level)
    if getattr(args, "verbose", False):
        logging.getLogger().setLevel(logging.DEBUG)

    from gaitwatch.daemon.app import Daemon

    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        logger.info("signal %s received: stopping", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    daemon = Daemon(runtime)
    try:
        daemon.start()
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"gaitwatch: cannot start: {exc}", file=sys.stderr)
        return 1
    try:
        while not stop.wait(1.0):
            pass
    finally:
        daemon.stop()
    return daemon.exit_status
