"""The pending-results journal: results the database refused for now, kept beside it.

``<database>.pending.json`` holds, as JSON numbers and names only (never a pixel), the
episode results the writer could not store yet. It is replaced atomically (written to
``.tmp``, flushed, renamed) whenever that list changes, removed once it is empty, and
read back at the next start, so a result outlives a full disk, a read-only file or a
restart. Where even the journal cannot be written (the disk is full), the results stay
in memory and the writer says so.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from gaitwatch.daemon.workers import EpisodeResult

logger = logging.getLogger(__name__)

VERSION = 1
_FIELDS = {f.name for f in fields(EpisodeResult)}


def journal_path(database: Path) -> Path:
    """Where the journal of ``database`` lives: beside it, in the same folder."""
    return database.with_name(database.name + ".pending.json")


def _plain(value: Any) -> Any:
    # numpy scalars and tuples reach here from the gait computation
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a number the journal can hold")


def save(path: Path, results: list[EpisodeResult]) -> None:
    """Replace the journal with ``results`` (remove it when empty); OSError when it cannot."""
    if not results:
        path.unlink(missing_ok=True)
        return
    text = json.dumps({"version": VERSION, "results": [asdict(r) for r in results]}, default=_plain)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # nothing half-written stays behind
        raise


def load(path: Path) -> list[EpisodeResult]:
    """The results a previous run left in the journal ([] when there is none).

    Raises
    ------
    ValueError
        When the file is not a journal this version wrote (it is left in place).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    try:
        doc = json.loads(text)
        if doc.get("version") != VERSION:
            raise ValueError(f"version {doc.get('version')!r}, expected {VERSION}")
        return [
            EpisodeResult(**{k: v for k, v in r.items() if k in _FIELDS}) for r in doc["results"]
        ]
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ValueError(
            f"the pending-results journal {path} cannot be read ({exc}); move it away to start "
            "without the results it holds"
        ) from None
