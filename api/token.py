"""The API's bearer token: generated on first start into a file only its owner can read.

``load_or_create_token(path) -> str`` returns the token in ``path``, creating the file
(mode 0600, 43 URL-safe characters from ``secrets``) when it does not exist. A token file
that others can read is made private again, with a warning.
"""

from __future__ import annotations

import logging
import os
import secrets
from pathlib import Path

logger = logging.getLogger(__name__)

MIN_TOKEN_CHARS = 16


def load_or_create_token(path: str | os.PathLike[str]) -> str:
    """The bearer token stored in ``path``; created (0600) on first use.

    Raises
    ------
    ValueError
        When the file exists but holds no usable token (empty or too short).
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except FileExistsError:
        return _read(path)
    except FileNotFoundError:
        raise FileNotFoundError(
            f"cannot create the API token file {path}: the folder {path.parent} does not "
            "exist; create it or set [api] token_file elsewhere"
        ) from None
    token = secrets.token_urlsafe(32)
    try:
        os.write(fd, (token + "\n").encode("ascii"))
    finally:
        os.close(fd)
    path.chmod(0o600)
    logger.info("created a new API token in %s", path)
    return token


def _read(path: Path) -> str:
    mode = path.stat().st_mode & 0o777
    if mode & 0o077:
        logger.warning(
            "API token file %s is readable by others (mode %o); setting 0600", path, mode
        )
        path.chmod(0o600)
    token = path.read_text(encoding="ascii").strip()
    if len(token) < MIN_TOKEN_CHARS:
        raise ValueError(
            f"the API token file {path} holds no usable token (fewer than {MIN_TOKEN_CHARS} "
            "characters); delete it and a new one is created at the next start"
        )
    return token
