"""The API's bearer token: generated on first start into a file only its owner can read.

``load_or_create_token(path) -> str`` returns the token in ``path``, creating the file
(mode 0600, 43 URL-safe characters from ``secrets``) when it does not exist. A token file
that others can read is made private again, with a warning.
"""

from __future__ import annotations

import logging
import os
import secrets
import stat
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
    if path.is_symlink():
        raise ValueError(
            f"the API token file {path} is a symbolic link; gaitwatch will not read or chmod "
            "its target: give [api] token_file a plain path"
        )
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY | os.O_NOFOLLOW, 0o600)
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
    # O_NOFOLLOW and fstat/fchmod on the open file: a link swapped in meanwhile is refused
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as exc:
        raise ValueError(
            f"cannot open the API token file {path} ({exc.strerror}); give [api] token_file "
            "the path of a plain file, or of none (it is created)"
        ) from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ValueError(
            f"the API token file {path} is not a regular file; give [api] token_file the "
            "path of a file (it is created when absent)"
        )
    with os.fdopen(fd, "rb") as f:
        mode = st.st_mode & 0o777
        if mode & 0o077:
            logger.warning(
                "API token file %s is readable by others (mode %o); setting 0600", path, mode
            )
            os.fchmod(f.fileno(), 0o600)
        raw = f.read(4096)
    try:
        token = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        token = ""
    if len(token) < MIN_TOKEN_CHARS:
        raise ValueError(
            f"the API token file {path} holds no usable token (fewer than {MIN_TOKEN_CHARS} "
            "characters); delete it and a new one is created at the next start"
        )
    return token
