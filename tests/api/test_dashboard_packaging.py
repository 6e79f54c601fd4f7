"""The dashboard's files are package data: every file in api/dashboard/ matches a glob of
``[tool.setuptools.package-data] "gaitwatch.api"``, so an installed wheel serves the page."""

from __future__ import annotations

import tomllib
from fnmatch import fnmatch
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_every_dashboard_file_is_package_data() -> None:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    globs = config["tool"]["setuptools"]["package-data"]["gaitwatch.api"]
    folder = REPO / "api" / "dashboard"
    files = sorted(p.relative_to(REPO / "api").as_posix() for p in folder.rglob("*") if p.is_file())
    assert {"dashboard/index.html", "dashboard/dashboard.js", "dashboard/plot.js"} <= set(files)
    missing = [f for f in files if not any(fnmatch(f, g) for g in globs)]
    assert missing == [], f"add these to package-data of gaitwatch.api: {missing}"


def test_the_page_fetches_nothing_from_elsewhere() -> None:
    for path in (REPO / "api" / "dashboard").iterdir():
        text = path.read_text(encoding="utf-8")
        for needle in ("http://", "https://", "//cdn", "@import"):
            # the only URL allowed is the SVG namespace, which is a name, never fetched
            assert needle not in text.replace("http://www.w3.org/2000/svg", ""), (path, needle)
