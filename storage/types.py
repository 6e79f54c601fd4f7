"""Column types that SQLite STRICT tables accept: times and dates stored as fixed-width TEXT.

SQLite has no date type and STRICT tables only accept INTEGER, REAL, TEXT, BLOB and
ANY, so SQLAlchemy's ``DateTime``/``Date`` (rendered ``DATETIME``/``DATE``) cannot be
used. Times are stored in UTC as ``YYYY-MM-DDTHH:MM:SS.ffffffZ`` (27 characters, so
string order is time order and range queries use the index); dates as ``YYYY-MM-DD``.
"""

from __future__ import annotations

from datetime import UTC, date, datetime
from typing import Any

from sqlalchemy import Text
from sqlalchemy.engine import Dialect
from sqlalchemy.types import TypeDecorator

UTC_FORMAT = "%Y-%m-%dT%H:%M:%S.%fZ"


def format_utc(value: datetime) -> str:
    """The stored text of an aware datetime; naive ones are refused (they have no offset).

    Raises
    ------
    ValueError
        For a naive datetime, or one whose UTC time falls outside the years 1-9999
        (``0001-01-01T00:00:00+05:00`` is in year 0 in UTC).
    """
    if value.tzinfo is None or value.utcoffset() is None:
        raise ValueError(
            f"datetime {value.isoformat()} has no UTC offset; pass an aware datetime, "
            "for example datetime.now(UTC)"
        )
    try:
        utc = value.astimezone(UTC)
    except OverflowError:
        raise ValueError(
            f"datetime {value.isoformat()} is outside the years 1-9999 once converted to UTC"
        ) from None
    # The year zero-padded by hand: strftime('%Y') writes year 999 as '999', which sorts
    # after '2026' and broke range queries before the year 1000.
    return f"{utc.year:04d}-{utc:%m-%dT%H:%M:%S.%f}Z"


def parse_utc(text: str) -> datetime:
    """The aware UTC datetime of a stored text."""
    # fromisoformat (C) reads the fixed-width text ~10x faster than strptime; the API's
    # balance route parses thousands per request
    return datetime.fromisoformat(text).replace(tzinfo=UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """An aware datetime, stored as UTC text; reads back with ``tzinfo=UTC``."""

    impl = Text
    cache_ok = True

    def process_bind_param(self, value: Any, dialect: Dialect) -> str | None:
        if value is None:
            return None
        if not isinstance(value, datetime):
            raise TypeError(f"expected a datetime, got {type(value).__name__}")
        return format_utc(value)

    def process_result_value(self, value: Any, dialect: Dialect) -> datetime | None:
        return None if value is None else parse_utc(value)


class IsoDate(TypeDecorator[date]):
    """A calendar date (a local day of the person), stored as ``YYYY-MM-DD`` text."""

    impl = Text
    cache_ok = True

    def process_bind_param(self, value: Any, dialect: Dialect) -> str | None:
        if value is None:
            return None
        if isinstance(value, datetime) or not isinstance(value, date):
            raise TypeError(f"expected a date, got {type(value).__name__}")
        return value.isoformat()

    def process_result_value(self, value: Any, dialect: Dialect) -> date | None:
        return None if value is None else date.fromisoformat(value)
