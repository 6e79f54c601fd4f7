"""A writer process for the crash and concurrency tests (run as a script, not collected).

``python writer_process.py DB MODE N``:

- ``pause``: record N episodes, print ``committed <id>`` after each, then start episode
  N+1, flush all its rows inside the open transaction, print ``flushed`` and block on
  stdin (the test kills it there, or writes a line to let it commit).
- ``loop``: record episodes forever (N is ignored), printing ``committed <id>`` after each.
"""

from __future__ import annotations

import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from episode_factory import make_episode  # noqa: E402
from sqlalchemy import event  # noqa: E402

from gaitwatch.storage.db import open_database  # noqa: E402
from gaitwatch.storage.repository import record_episode  # noqa: E402


def main() -> None:
    path, mode, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    rng = np.random.default_rng(7)
    database = open_database(path)
    start = datetime(2026, 11, 1, 9, 0, tzinfo=UTC)
    i = 0
    print("ready", flush=True)
    while mode == "loop" or i < count:
        with database.session(write=True) as session:
            episode = make_episode(rng, start + timedelta(minutes=i), n_steps=6 + i % 5)
            print(f"committed {record_episode(session=session, episode=episode)}", flush=True)
        i += 1
    with database.session(write=True) as session:

        def hold(session_: object, _context: object) -> None:
            print("flushed", flush=True)
            sys.stdin.readline()

        event.listen(session, "after_flush", hold)
        episode = make_episode(rng, start + timedelta(minutes=i), n_steps=12)
        print(f"committed {record_episode(session=session, episode=episode)}", flush=True)
    database.close()


if __name__ == "__main__":
    main()
