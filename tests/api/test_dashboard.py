"""The dashboard in a real headless Chromium (Debian's /usr/bin/chromium, driven by
Playwright, which never downloads a browser here) against a real uvicorn server over a real
SQLite file holding a month of walks with a known downward trend (`month_of_walks`)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from datetime import date, datetime, time, timedelta
from pathlib import Path

import httpx
import numpy as np
import pytest
from month_of_walks import GAP_DAY, LAST_DAY, NOW, TZ, factory, seed_month

from gaitwatch.api.app import create_app
from gaitwatch.api.server import ApiServer
from gaitwatch.storage import repository
from gaitwatch.storage.db import open_database
from gaitwatch.storage.reports import load_report

playwright_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TOKEN = "dashboard-test-token-0123456789"
HEALTH = {
    "status": "ok",
    "version": "0.1.0",
    "cameras": [{"name": "hallway", "state": "running", "fps": 20.0}],
    "queue_depth": 0,
    "workers": 1,
}
#: Playwright's waits, in ms: generous, since the two-core test machine may be busy.
WAIT_MS = 90_000
SCREENSHOTS = Path("/tmp")  # looked at by eye; never written into the repository


def _serve(database: object, health: dict | None = None) -> ApiServer:
    body = HEALTH if health is None else health
    app = create_app(database=database, token=TOKEN, health=lambda: body, tz=TZ,
                     clock=lambda: NOW)  # fmt: skip
    server = ApiServer(app, "127.0.0.1", 0)
    server.start()
    return server


@pytest.fixture(scope="module")
def month(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ApiServer, object]]:
    database = open_database(tmp_path_factory.mktemp("month") / "gaitwatch.db")
    seed_month(database)
    server = _serve(database)
    yield server, database
    server.stop()
    database.close()


@pytest.fixture(scope="module")
def empty(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ApiServer]:
    database = open_database(tmp_path_factory.mktemp("empty") / "gaitwatch.db")
    server = _serve(database)
    yield server
    server.stop()
    database.close()


@pytest.fixture(scope="module")
def new_box(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ApiServer]:
    """Three days of walks since the box was installed, its camera now down."""
    database = open_database(tmp_path_factory.mktemp("new") / "gaitwatch.db")
    make_episode = factory().make_episode
    rng = np.random.default_rng(3)
    with database.session(write=True) as session:
        for d in (3, 2, 1):
            for hour in (9, 17):
                start = datetime.combine(NOW.date() - timedelta(days=d), time(hour), tzinfo=TZ)
                repository.record_episode(session=session, episode=make_episode(rng, start))
    down = {**HEALTH, "status": "degraded",
            "cameras": [{"name": "hallway", "state": "error", "fps": None}]}  # fmt: skip
    server = _serve(database, down)
    yield server
    server.stop()
    database.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"needs Debian's Chromium at {CHROMIUM}: apt-get install -y chromium")
    os.environ["PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD"] = "1"
    with playwright_api.sync_playwright() as p:
        # launch() gives Chromium a fresh temporary user-data-dir, removed at close
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def page(browser: object) -> Iterator[object]:
    """A fresh browser session (a new context: no storage carried over from another)."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})  # type: ignore[attr-defined]
    context.set_default_timeout(WAIT_MS)
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors
    yield pg
    context.close()
    assert errors == [], errors


def _sign_in(pg: object, url: str, token: str = TOKEN) -> None:
    pg.goto(url)  # type: ignore[attr-defined]
    pg.focus("#token")  # type: ignore[attr-defined]
    pg.keyboard.type(token)  # type: ignore[attr-defined]
    pg.keyboard.press("Enter")  # the form works from the keyboard alone


def _flagged_days(database: object, first: date, last: date) -> list[str]:
    """Days whose stored nightly report raised a warning or an alert, read from the database."""
    out = []
    with database.session() as session:  # type: ignore[attr-defined]
        day = first
        while day <= last:
            report = load_report(session=session, day=day)
            if report and any(f.severity in ("warning", "alert") for f in report.flags):
                out.append(day.isoformat())
            day += timedelta(days=1)
    return out


def test_the_page_holds_no_data_without_the_token(month: tuple[ApiServer, object], page) -> None:
    server, _ = month
    api_answers: list[int] = []
    page.on("response", lambda r: api_answers.append(r.status) if "/api/" in r.url else None)
    page.goto(server.url + "/")
    assert page.locator("#login").is_visible() and page.locator("#main").is_hidden()
    assert api_answers == []  # nothing asked for without a token
    _sign_in(page, server.url + "/", "not-the-token-0123456789")
    # a selector wait: the page's CSP (no eval) refuses Playwright's wait_for_function
    page.locator("#login-error", has_text="refused").wait_for()
    assert "refused" in page.locator("#login-error").inner_text()
    assert page.locator("#main").is_hidden() and page.locator("svg.trend").count() == 0
    assert api_answers and set(api_answers) == {401}
    assert page.evaluate("sessionStorage.length") == 0  # the wrong token is not kept


def test_trends_flags_and_words_from_a_month_of_walks(
    month: tuple[ApiServer, object], page
) -> None:
    server, database = month
    _sign_in(page, server.url + "/")
    page.wait_for_selector("body[data-loaded=true]")
    page.select_option("#period", "28")
    page.wait_for_selector("body[data-days='28']")
    first = NOW.date() - timedelta(days=27)
    walked = [first + timedelta(days=i) for i in range(28)]
    walked = [d.isoformat() for d in walked if d <= LAST_DAY and d != GAP_DAY]
    flagged = _flagged_days(database, first, NOW.date())
    assert len(walked) == 26 and flagged  # the decline raised warnings
    for key in ("speed_mps", "cadence_spm", "step_length_m", "stride_time_cv_pct",
                "double_support_pct"):  # fmt: skip
        fig = page.locator(f"figure[data-key={key}]")
        dates = fig.locator("circle.point").evaluate_all("els => els.map(e => e.dataset.date)")
        assert dates == walked, key  # one dot per day with a walk, none on the gap day
        marks = fig.locator(".flag-mark").evaluate_all("els => els.map(e => e.dataset.date)")
        assert marks == flagged, key
        assert fig.locator("rect.baseline-band").count() == 1, key
    speed = page.locator("figure[data-key=speed_mps] circle.point")
    ys = speed.evaluate_all("els => els.map(e => Number(e.getAttribute('cy')))")
    assert ys[-1] > ys[0] + 50  # SVG y grows downwards: the walks got slower
    evidence = page.locator("#evidence").inner_text()
    assert "walking speed" in evidence and "below usual for" in evidence
    # the score is still in its good band, but the month's walks have worsened: not green
    headline = page.locator("#balance-level")
    assert "worsened" in headline.inner_text() and "moderate" in headline.get_attribute("class")
    rows = page.locator("#episode-table tbody tr")
    assert rows.count() == 20
    assert "could not be measured" in rows.first.inner_text()  # the failed walk, newest
    assert "synthetic failed" in rows.first.inner_text()  # with its reason
    assert page.locator("#flagged-list li").count() == len(flagged)
    assert page.evaluate("localStorage.length") == 0
    assert page.evaluate("sessionStorage.getItem('gaitwatch-token')") == TOKEN


def test_printable_report_opens_from_the_page(month: tuple[ApiServer, object], page) -> None:
    server, _ = month
    _sign_in(page, server.url + "/")
    page.wait_for_selector("body[data-loaded=true]")
    with page.context.expect_page() as popup:
        page.click("#open-report")
    report = popup.value
    report.wait_for_load_state()
    assert f"Nightly gait report, {LAST_DAY.strftime('%A %d %B %Y')}" in report.inner_text("h1")
    assert report.locator("svg.trend").count() == 5
    assert report.locator("script").count() == 0


def test_the_token_lasts_for_the_tab_only(month: tuple[ApiServer, object], browser) -> None:
    server, _ = month
    first = browser.new_context()
    first.set_default_timeout(WAIT_MS)
    pg = first.new_page()
    _sign_in(pg, server.url + "/")
    pg.wait_for_selector("body[data-loaded=true]")
    pg.reload()  # same tab: still signed in
    pg.wait_for_selector("body[data-loaded=true]")
    first.close()
    second = browser.new_context()  # a new browser session: asked again
    second.set_default_timeout(WAIT_MS)
    pg2 = second.new_page()
    pg2.goto(server.url + "/")
    assert pg2.locator("#login").is_visible() and pg2.locator("#main").is_hidden()
    second.close()


def test_empty_database_shows_the_empty_state(empty: ApiServer, page) -> None:
    _sign_in(page, empty.url + "/")
    page.wait_for_selector("body[data-loaded=true]")
    box = page.locator("#empty")
    assert box.is_visible()
    assert "No walk measured yet" in box.inner_text() and "Is the camera on?" in box.inner_text()
    assert box.locator("a[href='/health']").count() == 1
    assert page.locator("#trends").is_hidden() and page.locator("svg.trend").count() == 0
    assert "Camera hallway: running" in page.locator("#cameras").inner_text()


def test_a_new_box_says_how_long_until_a_baseline_and_a_camera_down(
    new_box: ApiServer, page
) -> None:
    _sign_in(page, new_box.url + "/")
    page.wait_for_selector("body[data-loaded=true]")
    window = httpx.get(
        f"{new_box.url}/api/v1/trends", headers={"Authorization": f"Bearer {TOKEN}"}
    ).json()["baseline_window"]
    # every walk is in the recent week: none is old enough for the baseline yet
    assert window["episodes"] == 0 and window["needed"] == 5
    # the first walks age past the recent week in 4 days; 5 more at 2 a day take 3 more
    assert window["days_left"] == 7
    note = page.locator("#baseline-note").inner_text()
    assert "Not enough data for the usual range yet" in note
    assert "5 more measured walks" in note and "about 7 more days" in note
    assert page.locator("figure[data-key=speed_mps] rect.baseline-band").count() == 0
    assert page.locator("figure[data-key=speed_mps] circle.point").count() == 3
    cameras = page.locator("#cameras").inner_text()
    assert "down (error)" in cameras and "plugged in" in cameras
    assert "Something needs a look" in page.locator("#health-summary").inner_text()


@pytest.mark.parametrize("width", [390, 1280])
def test_screenshots_for_the_eye(month: tuple[ApiServer, object], browser, width: int) -> None:
    server, _ = month
    context = browser.new_context(viewport={"width": width, "height": 900})
    context.set_default_timeout(WAIT_MS)
    pg = context.new_page()
    _sign_in(pg, server.url + "/")
    pg.wait_for_selector("body[data-loaded=true]")
    # the plots fit the screen: no horizontal scrolling at a phone's width
    assert pg.evaluate("document.documentElement.scrollWidth") <= width
    svg_width = pg.locator("figure[data-key=speed_mps] svg").evaluate("e => e.clientWidth")
    assert 250 <= svg_width <= width
    pg.screenshot(path=str(SCREENSHOTS / f"gaitwatch-dashboard-{width}.png"), full_page=True)
    pg.emulate_media(media="print")
    assert pg.locator("#toolbar").is_hidden() and pg.locator("svg.trend").count() == 5
    context.close()
