#!/usr/bin/env python3
"""schemathesis over every route of ``/openapi.json``, every check on, against a real API.

Not part of the package; the measurement of issue 19 ("schemathesis over /openapi.json with
zero failures, conformance checks included"). It seeds a database as `load_api` does (plus
nightly reports of the last three days, so the report routes answer 200 too), starts the
API in a child process on a free loopback port and runs the ``schemathesis run`` command
line on its schema with ``--checks all`` (every phase: examples, coverage, fuzzing,
stateful). It exits with schemathesis's status (0: no failure) after printing its report.

The one setting beyond schemathesis's defaults is the project's (the same as
``tests/api/test_schemathesis.py``): a schema-valid request may still name no episode (404)
or hold a value the schema cannot express, such as ``until`` before ``since`` or a cursor
the API never gave (422 with a message); those count as accepted.

Usage::

    .venv/bin/python scripts/fuzz_api.py --max-examples 100 --seed 19
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import subprocess
import sys
import tempfile
from datetime import date, timedelta
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import load_api  # noqa: E402

CONVENTION = """\
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "404", "422"]
"""


def reports(path: Path) -> None:
    """Nightly reports of the last three days (the daemon computes one each night)."""
    from gaitwatch.storage.db import open_database
    from gaitwatch.storage.reports import compute_nightly_report
    from gaitwatch.storage.summaries import local_timezone

    db = open_database(path)
    with db.session(write=True) as session:
        for d in range(1, 4):
            day = date.today() - timedelta(days=d)
            compute_nightly_report(session=session, day=day, tz=local_timezone())
    db.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-examples", type=int, default=100, help="per operation and phase")
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--days", type=int, default=40)
    args = ap.parse_args()
    schemathesis = Path(sys.executable).with_name("schemathesis")
    if not schemathesis.exists():
        sys.exit(f"{schemathesis} not found: install the test extras (pip install -e '.[test]')")
    with tempfile.TemporaryDirectory(prefix="gw-fuzz-") as tmp:
        path = Path(tmp) / "fuzz.db"
        load_api.seed(path, args.days, 3)
        reports(path)
        config = Path(tmp) / "schemathesis.toml"
        config.write_text(CONVENTION)
        ctx = mp.get_context("spawn")
        port_q: Any = ctx.Queue()
        stop: Any = ctx.Event()
        proc = ctx.Process(target=load_api.serve, args=(str(path), port_q, stop), daemon=True)
        proc.start()
        port = port_q.get(timeout=60)
        try:
            command = [
                str(schemathesis),
                "--config-file",
                str(config),
                "run",
                f"http://127.0.0.1:{port}/openapi.json",
                "-H",
                f"Authorization: Bearer {load_api.TOKEN}",
                "--checks",
                "all",
                "--max-examples",
                str(args.max_examples),
                "--seed",
                str(args.seed),
                "--workers",
                "1",
            ]
            return subprocess.run(command, cwd=tmp, check=False).returncode
        finally:
            stop.set()
            proc.join(30)


if __name__ == "__main__":
    sys.exit(main())
