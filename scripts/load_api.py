#!/usr/bin/env python3
"""Load test of the REST API: C concurrent clients against a real uvicorn on loopback.

Not part of the package; the measurement of issue 19 ("the API holds 200 concurrent
clients"). It seeds a SQLite database in a temporary folder with ``--days`` days of
episodes (``--per-day`` a day, each with 8 steps and 6 strides), starts the API in a
child process (``create_app`` + ``ApiServer``, as the daemon does, so the clients do not
share its interpreter), and runs ``--clients`` clients in one asyncio loop (httpx) for
``--seconds`` seconds. Each client sends one request after the other, cycling through
the routes of ``--routes`` (default: summary, episodes, balance, health, one episode).
Each client has a connection of its own (``--client``: an httpx client each, as separate
browsers; ``httpx-shared``: one httpx pool for all; ``raw``: this script's lean client).

After the clients stop it measures the stall: how long until ``/health`` answers again
within 1 s. It prints one JSON line: clients, requests, requests per second, p50/p99/max
latency in seconds, per-route p50/p99, errors by kind (HTTP status or exception name;
a client time-out is ``--timeout`` seconds), the stall, and the CPU milliseconds per request
of the server process and of the clients (both share this machine's cores: on 2 cores the
clients' own cost bounds the rate) and the load average before the run (a shared machine).

Usage::

    .venv/bin/python scripts/load_api.py --clients 50 --seconds 20
    .venv/bin/python scripts/load_api.py --clients 200 --seconds 20 --routes summary,balance
    .venv/bin/python scripts/load_api.py --clients 50 --client raw
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import os
import statistics
import tempfile
import time
from collections import Counter, defaultdict
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

ROUTES = {
    "summary": "/api/v1/summary?days=30",
    "episodes": "/api/v1/episodes?limit=50",
    "balance": "/api/v1/balance",
    "health": "/health",
    "episode": "/api/v1/episodes/1",
    "nightly": "/api/v1/reports/nightly",
    "trends": "/api/v1/trends?days=56",
}
TOKEN = "load-test-token-0123456789abcdef"


def walk(start: datetime, k: int) -> Any:
    """One measured episode starting at ``start``, with 8 steps and 6 strides."""
    from gaitwatch.storage.schemas import EpisodeCreate

    steps = [
        {
            "side": "LR"[i % 2],
            "bout": 0,
            "heel_strike_s": 0.3 + 0.55 * i,
            "toe_off_s": 1.0 + 0.55 * i,
            "time_s": 0.55,
            "length_m": 0.62,
            "width_m": 0.1,
        }
        for i in range(8)
    ]
    strides = [
        {
            "side": "LR"[i % 2],
            "bout": 0,
            "start_s": 0.3 + 0.55 * i,
            "end_s": 1.4 + 0.55 * i,
            "time_s": 1.1,
            "length_m": 1.24,
            "speed_mps": 1.12,
            "stance_pct": 62.0,
            "swing_pct": 38.0,
            "double_support_pct": 24.0,
            "knee_rom_deg": 55.0,
            "hip_rom_deg": 38.0,
        }
        for i in range(6)
    ]
    gait = {
        "speed_mps": 1.1 + 0.001 * k,
        "cadence_spm": 108.0,
        "step_length_m": 0.62,
        "stride_length_m": 1.24,
        "step_width_m": 0.1,
        "stride_time_s": 1.1,
        "stride_time_cv_pct": 2.5,
        "stance_pct": 62.0,
        "swing_pct": 38.0,
        "double_support_pct": 24.0,
        "steps": 8,
        "strides": 6,
        "duration_s": 5.0,
        "distance_m": 5.5,
        "quality": 0.8,
    }
    return EpisodeCreate(
        camera="hallway",
        start=start,
        end=start + timedelta(seconds=5),
        status="measured",
        quality=0.8,
        gait=gait,
        steps=steps,
        strides=strides,
    )


def seed(path: Path, days: int, per_day: int) -> None:
    """``days`` days of ``per_day`` measured episodes up to now."""
    from gaitwatch.storage.db import open_database
    from gaitwatch.storage.repository import record_episode

    db = open_database(path)
    now = datetime.now(UTC)
    with db.session(write=True) as session:
        for d in range(days):
            for k in range(per_day):
                start = now - timedelta(days=d, hours=2 * k + 1)
                record_episode(session=session, episode=walk(start, k))
    db.close()


def write_walks(path: str, every_s: float, stop: Any, written: Any) -> None:
    """Another process, like the daemon's writer: one new walk every ``every_s`` seconds
    (each commit makes every cached answer stale, so the clients meet the misses too)."""
    from gaitwatch.storage.db import open_database
    from gaitwatch.storage.repository import record_episode

    db = open_database(Path(path))
    while not stop.wait(every_s):
        with db.session(write=True) as session:
            record_episode(session=session, episode=walk(datetime.now(UTC), written.value))
        written.value += 1
    db.close()


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc), else None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def serve(path: str, port_out: Any, stop: Any) -> None:
    """The child process: the API over the seeded database, until ``stop`` is set."""
    from gaitwatch.api.app import create_app
    from gaitwatch.api.server import ApiServer
    from gaitwatch.storage.db import open_database

    db = open_database(path)
    health = {"status": "ok", "version": "load", "cameras": [], "queue_depth": 0, "workers": 1}
    app = create_app(database=db, token=TOKEN, health=lambda: health)
    server = ApiServer(app, "127.0.0.1", 0)
    server.start()
    port_out.put(server.port)
    stop.wait()
    server.stop()
    db.close()


class RawHttp:
    """One keep-alive HTTP/1.1 connection read with asyncio streams (``--client raw``).

    httpx costs the clients about 3.5 ms of CPU a request, five times the server's cached
    answer, and on 2 shared cores the clients' own queue then sets the latencies. This
    client costs a fraction of that, so its latencies are closer to what a caregiver's
    browser on another device would see. It sends one GET at a time and reads the status
    line, the headers and ``Content-Length`` bytes of body (the API never chunks).
    """

    def __init__(self, host: str, port: int, timeout: float) -> None:
        self.host, self.port, self.timeout = host, port, timeout
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def get(self, path: str) -> int:
        try:
            return await asyncio.wait_for(self._get(path), self.timeout)
        except BaseException:
            await self.close()  # the connection's state is unknown now
            raise

    async def _get(self, path: str) -> int:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        assert self.reader is not None
        self.writer.write(
            f"GET {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
            f"Authorization: Bearer {TOKEN}\r\n\r\n".encode("ascii")
        )
        head = await self.reader.readuntil(b"\r\n\r\n")
        status = int(head[9:12])
        lower = head.lower()
        at = lower.find(b"\r\ncontent-length:")
        if at < 0:
            raise ValueError(f"answer to {path} has no Content-Length")
        end = lower.index(b"\r\n", at + 2)
        await self.reader.readexactly(int(lower[at + 17 : end]))
        if b"\r\nconnection: close" in lower:
            await self.close()
        return status

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer, self.reader = None, None


async def client(
    fetch: Any, paths: list[str], until: float, out: list[tuple[str, float, str]], offset: int
) -> None:
    """One client: a GET after the other through ``fetch(path) -> status`` until ``until``."""
    i = offset
    while time.monotonic() < until:
        path = paths[i % len(paths)]
        i += 1
        t0 = time.monotonic()
        try:
            code = await fetch(path)
            kind = "ok" if code < 400 else str(code)
        except Exception as exc:  # a time-out or a refused connection is an error to count
            kind = type(exc).__name__
        out.append((path, time.monotonic() - t0, kind))


def pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    return (
        round(statistics.quantiles(values, n=100, method="inclusive")[q - 1], 4)
        if len(values) > 1
        else round(values[0], 4)
    )


async def load(
    base: str,
    clients: int,
    seconds: float,
    paths: list[str],
    timeout: float,
    client_kind: str = "httpx",
) -> dict:
    import httpx

    out: list[tuple[str, float, str]] = []
    headers = {"Authorization": f"Bearer {TOKEN}"}
    if client_kind == "httpx-shared":
        # all clients through one pool of ``clients`` connections (the script's first
        # form): httpcore's pool then adds its own queueing, p99 about 8x p50 at 50 clients
        limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
        pools = [httpx.AsyncClient(base_url=base, headers=headers, timeout=timeout, limits=limits)]
    else:  # as many clients as browsers: one client, one connection each
        pools = [
            httpx.AsyncClient(base_url=base, headers=headers, timeout=timeout)
            for _ in range(clients)
        ]
    url = httpx.URL(base)
    raws = [RawHttp(url.host, url.port or 80, timeout) for _ in range(clients)]

    def via_httpx(http: httpx.AsyncClient) -> Any:
        async def fetch(path: str) -> int:
            return (await http.get(path)).status_code

        return fetch

    if client_kind == "raw":
        fetchers = [r.get for r in raws]
    else:
        fetchers = [via_httpx(pools[k % len(pools)]) for k in range(clients)]
    t0 = time.monotonic()
    until = t0 + seconds
    await asyncio.gather(*(client(fetchers[k], paths, until, out, k) for k in range(clients)))
    wall = time.monotonic() - t0
    for raw in raws:
        await raw.close()
    for pool in pools:
        await pool.aclose()
    # the stall: how long after the clients stop until /health answers within 1 s
    t1 = time.monotonic()
    stall = None
    async with httpx.AsyncClient(base_url=base, timeout=1.0) as probe:
        while time.monotonic() - t1 < 300:
            try:
                if (await probe.get("/health")).status_code == 200:
                    stall = round(time.monotonic() - t1, 3)
                    break
            except httpx.HTTPError:
                pass
    lat = [d for _, d, _ in out]
    by_route: dict[str, list[float]] = defaultdict(list)
    for p, d, kind in out:
        if kind == "ok":
            by_route[p].append(d)
    errors = Counter(kind for _, _, kind in out if kind != "ok")
    return {
        "clients": clients,
        "seconds": round(wall, 2),
        "requests": len(out),
        "rps": round(len(out) / wall, 1),
        "p50_s": pct(lat, 50),
        "p99_s": pct(lat, 99),
        "max_s": round(max(lat), 4) if lat else None,
        "routes": {
            p: {"n": len(v), "p50_s": pct(v, 50), "p99_s": pct(v, 99)} for p, v in by_route.items()
        },
        "errors": dict(errors),
        "stall_after_s": stall,
        "client": client_kind,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--routes", default="summary,episodes,balance,health,episode")
    ap.add_argument("--days", type=int, default=60)
    ap.add_argument("--per-day", type=int, default=6)
    ap.add_argument("--timeout", type=float, default=30.0, help="client time-out, seconds")
    ap.add_argument(
        "--client",
        choices=("httpx", "httpx-shared", "raw"),
        default="httpx",
        help="httpx: one httpx client (one connection) per simulated client, as separate "
        "browsers are; httpx-shared: all through one httpx pool (the first form of this "
        "script, whose pool queues requests itself); raw: a lean HTTP/1.1 client over "
        "asyncio streams that leaves the shared cores to the server (see RawHttp)",
    )
    ap.add_argument(
        "--write-every",
        type=float,
        default=0.0,
        help="seconds between walks written by another process during the run (0: none)",
    )
    args = ap.parse_args()
    paths = [ROUTES[r] for r in args.routes.split(",")]
    with tempfile.TemporaryDirectory(prefix="gw-load-") as tmp:
        path = Path(tmp) / "load.db"
        seed(path, args.days, args.per_day)
        ctx = mp.get_context("spawn")
        port_q, stop = ctx.Queue(), ctx.Event()
        proc = ctx.Process(target=serve, args=(str(path), port_q, stop), daemon=True)
        proc.start()
        port = port_q.get(timeout=60)
        written = ctx.Value("i", 0)
        writer = None
        if args.write_every > 0:
            writer = ctx.Process(
                target=write_walks, args=(str(path), args.write_every, stop, written), daemon=True
            )
            writer.start()
        load_avg = os.getloadavg()[0]
        server0, client0 = process_cpu_s(proc.pid), time.process_time()
        try:
            result = asyncio.run(
                load(
                    f"http://127.0.0.1:{port}",
                    args.clients,
                    args.seconds,
                    paths,
                    args.timeout,
                    args.client,
                )
            )
            server1, client1 = process_cpu_s(proc.pid), time.process_time()
        finally:
            stop.set()
            proc.join(30)
            if writer is not None:
                writer.join(30)
    n = max(result["requests"], 1)
    # the stall probe's few requests are in both counts; negligible against thousands
    result["server_cpu_ms_per_request"] = (
        round(1000 * (server1 - server0) / n, 3)
        if server0 is not None and server1 is not None
        else None
    )
    result["client_cpu_ms_per_request"] = round(1000 * (client1 - client0) / n, 3)
    result["load_avg_1min_before"] = round(load_avg, 2)
    result["routes_mix"] = args.routes
    result["walks_written"] = written.value
    print(json.dumps(result))


if __name__ == "__main__":
    main()
