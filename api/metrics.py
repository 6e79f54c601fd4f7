"""``GET /metrics``: the box's counters in the Prometheus text format, behind the token.

The daemon's objects keep their own counters (capture threads, the worker pool, the
database writer); `DaemonCollector` reads them at each scrape from the same callback that
serves ``/health`` (`gaitwatch.daemon.app.Daemon.health`), so no count is kept twice and
``/health`` stays free of gait data. `RequestCounter` counts the API's own requests by
route template (never the raw path: ids would make a series each) and status code.

Metric names (all prefixed ``gaitwatch_``):

======================================  =======  ============================================
``episodes_total{status}``              counter  episodes stored by the writer, per status
``queue_depth``                         gauge    episodes waiting for a worker
``results_held``                        gauge    results the database refused, to be retried
``processing_seconds_total``            counter  worker time spent on episodes
``processed_media_seconds_total``       counter  duration of the walks those episodes covered
``processing_realtime_factor``          gauge    the ratio of the two (below 1 keeps up)
``camera_frames_total{camera}``         counter  frames read
``camera_frames_dropped_total{camera}`` counter  frames dropped because the pipeline lagged
``camera_frames_corrupt_total{camera}`` counter  reads that failed or had the wrong size
``camera_reconnects_total{camera}``     counter  reconnection attempts of a live source
``camera_state{camera,state}``          gauge    1 for the camera's current state, else 0
``camera_fps{camera}``                  gauge    measured frame rate
``workers{state}``                      gauge    worker processes configured, alive, busy
``worker_restarts_total``               counter  workers replaced after dying or hanging
``database_write_failures_total``       counter  writer transactions that failed
``api_requests_total{route,code}``      counter  API requests answered
``health_ok``                           gauge    1 when /health says ok, 0 when degraded
``build_info{version}``                 gauge    always 1
======================================  =======  ============================================
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, Counter, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.registry import Collector
from starlette.routing import Mount
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from gaitwatch.api.deps import require_token

logger = logging.getLogger(__name__)

PREFIX = "gaitwatch_"
CAMERA_STATES = ("starting", "running", "reconnecting", "ended", "error")
# what became of an episode; "processing" (a row while it waits for a worker) is not counted
STATUSES = ("measured", "unmeasurable", "too_short", "skipped", "failed", "interrupted")


def _num(mapping: Mapping[str, Any], key: str) -> float:
    value = mapping.get(key)
    return float(value) if isinstance(value, int | float) else 0.0


class DaemonCollector(Collector):
    """Turns the daemon's status dict (``stats()``, the /health callback) into metrics."""

    def __init__(self, stats: Callable[[], Mapping[str, Any]], version: str) -> None:
        self.stats = stats
        self.version = version

    def collect(self) -> Iterator[Any]:
        info = GaugeMetricFamily(PREFIX + "build_info", "gaitwatch version", labels=["version"])
        info.add_metric([self.version], 1.0)
        yield info
        try:
            s = dict(self.stats())
        except Exception:  # a broken callback must not hide the API request counts
            logger.exception("the status callback of /metrics failed")
            yield GaugeMetricFamily(PREFIX + "health_ok", "1 when /health says ok", value=0.0)
            return
        yield GaugeMetricFamily(
            PREFIX + "health_ok", "1 when /health says ok", value=float(s.get("status") == "ok")
        )
        yield GaugeMetricFamily(
            PREFIX + "queue_depth", "episodes waiting for a worker", value=_num(s, "queue_depth")
        )
        storage = s.get("storage") or {}
        written = CounterMetricFamily(
            PREFIX + "episodes", "episodes stored by the writer, per status", labels=["status"]
        )
        by_status = storage.get("written_by_status") or {}
        for status in (*STATUSES, *sorted(set(by_status) - set(STATUSES))):
            written.add_metric([status], _num(by_status, status))
        yield written
        yield GaugeMetricFamily(
            PREFIX + "results_held",
            "results the database refused, held to be written again",
            value=_num(storage, "held"),
        )
        yield CounterMetricFamily(
            PREFIX + "database_write_failures",
            "database writer transactions that failed",
            value=_num(storage, "errors"),
        )
        yield from self._workers(s.get("worker_pool") or {}, s)
        yield from self._cameras(list(s.get("cameras") or []))

    def _workers(self, pool: Mapping[str, Any], s: Mapping[str, Any]) -> Iterator[Any]:
        workers = GaugeMetricFamily(
            PREFIX + "workers", "worker processes by state", labels=["state"]
        )
        workers.add_metric(["configured"], _num(pool, "count"))
        workers.add_metric(["alive"], _num(pool, "alive") if pool else _num(s, "workers"))
        workers.add_metric(["busy"], _num(pool, "busy"))
        yield workers
        yield CounterMetricFamily(
            PREFIX + "worker_restarts",
            "worker processes replaced after dying or hanging",
            value=_num(pool, "replaced"),
        )
        busy_s, media_s = _num(pool, "processing_s"), _num(pool, "processed_media_s")
        yield CounterMetricFamily(
            PREFIX + "processing_seconds", "worker time spent on episodes", value=busy_s
        )
        yield CounterMetricFamily(
            PREFIX + "processed_media_seconds",
            "duration of the walks the workers processed",
            value=media_s,
        )
        rtf = GaugeMetricFamily(
            PREFIX + "processing_realtime_factor",
            "processing time over walk duration since start (below 1 keeps up)",
        )
        if media_s > 0:
            rtf.add_metric([], busy_s / media_s)
        yield rtf

    def _cameras(self, cameras: list[Mapping[str, Any]]) -> Iterator[Any]:
        def family(name: str, text: str) -> CounterMetricFamily:
            return CounterMetricFamily(PREFIX + name, text, labels=["camera"])

        frames = family("camera_frames", "frames read")
        dropped = family("camera_frames_dropped", "frames dropped because the pipeline lagged")
        corrupt = family("camera_frames_corrupt", "reads that failed or had the wrong size")
        reconnects = family("camera_reconnects", "reconnection attempts of a live source")
        fps = GaugeMetricFamily(PREFIX + "camera_fps", "measured frame rate", labels=["camera"])
        state = GaugeMetricFamily(
            PREFIX + "camera_state", "1 for the camera's current state", labels=["camera", "state"]
        )
        for cam in cameras:
            name = str(cam.get("name"))
            frames.add_metric([name], _num(cam, "frames"))
            dropped.add_metric([name], _num(cam, "dropped"))
            corrupt.add_metric([name], _num(cam, "corrupt"))
            reconnects.add_metric([name], _num(cam, "reconnects"))
            fps.add_metric([name], _num(cam, "fps"))
            for st in CAMERA_STATES:
                state.add_metric([name, st], float(cam.get("state") == st))
        yield from (frames, dropped, corrupt, reconnects, fps, state)


def route_label(scope: Scope) -> str:
    """The route template of a routed request: its path with each path parameter's segment
    put back as ``{name}`` (``/api/v1/episodes/{episode_id}``); ``unmatched`` for no route.

    Rebuilt from the path rather than read from the route object, whose ``path`` is relative
    to the router it was declared in.
    """
    route = scope.get("route")
    if route is None:
        return "unmatched"
    if isinstance(route, Mount):  # static files: one label for the whole folder
        return f"{route.path}/{{path}}"
    segments = str(scope.get("path", "")).split("/")
    for name, value in dict(scope.get("path_params") or {}).items():
        for i in range(len(segments) - 1, -1, -1):
            if segments[i] == str(value):
                segments[i] = f"{{{name}}}"
                break
    return "/".join(segments)


class RequestCounter:
    """ASGI middleware counting answered requests by route template and status code."""

    def __init__(self, app: ASGIApp, counter: Counter) -> None:
        self.app = app
        self.counter = counter

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def counting_send(message: Message) -> None:
            if message["type"] == "http.response.start":
                self.counter.labels(route=route_label(scope), code=str(message["status"])).inc()
            await send(message)

        await self.app(scope, receive, counting_send)


def make_registry(
    stats: Callable[[], Mapping[str, Any]], version: str
) -> tuple[CollectorRegistry, Counter]:
    """A registry of its own per app (tests start many apps; the global one would clash)."""
    registry = CollectorRegistry(auto_describe=True)
    registry.register(DaemonCollector(stats, version))
    requests = Counter(
        PREFIX + "api_requests",
        "API requests answered, by route template and status code",
        labelnames=["route", "code"],
        registry=registry,
    )
    return registry, requests


router = APIRouter(tags=["metrics"])


@router.get(
    "/metrics",
    summary="Counters of the box in the Prometheus text format (token needed)",
    dependencies=[Depends(require_token)],
    response_class=Response,
    responses={
        200: {"content": {"text/plain": {}}, "description": "Prometheus text format 0.0.4"},
        401: {"description": "missing or wrong bearer token"},
    },
)
def get_metrics(request: Request) -> Response:
    registry: CollectorRegistry = request.app.state.metrics_registry
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
