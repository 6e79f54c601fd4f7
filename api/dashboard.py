"""The caregiver's dashboard: ``GET /`` serves the page, ``/dashboard/...`` its script and
style, shipped in the package (``gaitwatch/api/dashboard/``); nothing is fetched elsewhere.

The page holds no data: it asks for the token once, keeps it in the browser's
``sessionStorage`` (gone when the tab closes) and reads the token-guarded REST API.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

ASSETS = Path(__file__).resolve().parent / "dashboard"
#: Scripts and styles from this origin only; plots are inline SVG; the printable report
#: opened from the page is a blob whose inline style is allowed.
PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; connect-src 'self'; frame-ancestors 'none'; "
    "base-uri 'none'; form-action 'self'"
)
HEADERS = {
    "Content-Security-Policy": PAGE_CSP,
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-cache",
}

router = APIRouter(include_in_schema=False)


@router.get("/")
def get_dashboard() -> FileResponse:
    return FileResponse(ASSETS / "index.html", media_type="text/html", headers=HEADERS)


def mount_dashboard(app: FastAPI) -> None:
    """The page at ``/`` and its assets under ``/dashboard``."""
    if not (ASSETS / "index.html").is_file():
        raise RuntimeError(
            f"the dashboard's files are missing from {ASSETS}: reinstall gaitwatch "
            "(they are package data of gaitwatch.api)"
        )
    app.include_router(router)
    app.mount("/dashboard", StaticFiles(directory=ASSETS), name="dashboard")
