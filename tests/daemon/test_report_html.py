"""``gaitwatch report --html OUT``: the printable page of a day's report, run as the real
command on a real database holding a month of walks with a known downward trend."""

from __future__ import annotations

import subprocess
import sys
from datetime import timedelta
from html.parser import HTMLParser
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "api"))
from month_of_walks import GAP_DAY, LAST_DAY, TZ, seed_month  # noqa: E402

from gaitwatch.storage.db import open_database  # noqa: E402
from gaitwatch.storage.reports import load_report  # noqa: E402


class Elements(HTMLParser):
    """Counts tags and classes, and collects the text, of an HTML page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data: str) -> None:
        self.text.append(data)

    def count(self, tag: str, cls: str | None = None) -> int:
        return sum(
            1 for t, a in self.tags if t == tag and (cls is None or cls in (a.get("class") or ""))
        )


@pytest.fixture(scope="module")
def month_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("report") / "gaitwatch.db"
    database = open_database(path)
    seed_month(database)
    database.close()
    return path


def _report(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gaitwatch.daemon.cli", "report", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_report_html_has_the_numbers_and_the_plots(month_db: Path, tmp_path: Path) -> None:
    out = tmp_path / "report.html"
    done = _report("--database", str(month_db), "--date", LAST_DAY.isoformat(),
                   "--timezone", str(TZ), "--html", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "nightly report" in done.stdout  # the text report is still printed
    page = Elements()
    page.feed(out.read_text(encoding="utf-8"))
    text = " ".join(page.text)
    database = open_database(month_db)
    with database.session() as session:
        report = load_report(session=session, day=LAST_DAY)
        window = [LAST_DAY - timedelta(days=i) for i in range(28)]
        flagged = [
            d
            for d in window
            if (r := load_report(session=session, day=d))
            and any(f.severity in ("warning", "alert") for f in r.flags)
        ]
    database.close()
    assert report is not None and flagged
    assert page.count("script") == 0 and page.count("svg", "trend") == 5
    walked = [d for d in window if d != GAP_DAY]
    assert page.count("circle", "point") == 5 * len(walked)
    assert page.count("g", "flag-mark") == 5 * len(flagged)
    assert f"{report.medians['speed_mps']:.2f}" in text
    for flag in report.flags:
        assert flag.message in text
    assert LAST_DAY.strftime("%A %d %B %Y") in text
    assert not (tmp_path / ".report.html.partial").exists()


def test_report_html_refuses_a_missing_folder(month_db: Path, tmp_path: Path) -> None:
    target = tmp_path / "no-such-folder" / "report.html"
    done = _report("--database", str(month_db), "--html", str(target))
    assert done.returncode == 2
    assert "does not exist" in done.stderr and str(target.parent) in done.stderr
    assert not target.parent.exists()
