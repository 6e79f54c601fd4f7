"""A pool of tracker worker processes: episode silhouettes in, gait parameters out.

Each worker is a separate process (``spawn``), so a crash or a hang in the
numerical code never takes the daemon down. The main process keeps one duplex
pipe per worker: it sends one episode (its bit-packed silhouettes, in memory,
pickled through the pipe; never a file) and gets back one result. A dispatcher
thread hands episodes to idle workers, watches the busy ones and replaces a
worker that died (its episode is recorded ``failed``) or that exceeded
``episode_timeout_s`` (killed, recorded ``failed``).

Full-queue policy: `WorkerPool.submit` never blocks. When ``queue_size``
episodes already wait for a worker, the new episode is not queued but
recorded at once as ``skipped`` with the reason "worker queue full" (its
silhouettes are dropped). Every episode submitted thus produces exactly one
result through ``on_result``: measured, failed, skipped or interrupted.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, is_dataclass, replace
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.daemon.episodes import Episode
from gaitwatch.storage.models import STEP_FIELDS, STRIDE_FIELDS
from gaitwatch.tracker.camera import Camera

logger = logging.getLogger(__name__)

# Keys of [workers.tracker]: TrackerConfig fields, and the IPF's own under their names.
TRACKER_KEYS = (
    "target_px",
    "min_person_px",
    "init_refine_iterations",
    "init_noise_scale",
    "refine_M",
    "leg_search",
    "ankle_search",
    "legs_swap",
    "walk_backward",
    "builds",
    "floor_level",
    "retrack_frames",
)
IPF_KEYS = ("M", "interval_deg", "grid_points", "noise_per", "grounded")


def tracker_config(overrides: Mapping[str, Any]) -> Any:
    """A `TrackerConfig` from the ``[workers.tracker]`` table; ValueError names a bad key."""
    from gaitwatch.tracker import TrackerConfig

    unknown = sorted(set(overrides) - set(TRACKER_KEYS) - set(IPF_KEYS))
    if unknown:
        raise ValueError(
            f"workers.tracker: unknown key(s) {', '.join(unknown)}; accepted: "
            f"{', '.join(TRACKER_KEYS + IPF_KEYS)}"
        )
    # the tracker's own defaults (not IPFConfig's, which are the paper's), then the overrides
    base = TrackerConfig()
    ipf = replace(base.ipf, **{k: v for k, v in overrides.items() if k in IPF_KEYS})
    return replace(base, ipf=ipf, **{k: v for k, v in overrides.items() if k in TRACKER_KEYS})


@dataclass(frozen=True)
class WorkerContext:
    """What a worker needs besides the episode: only its own sub-config."""

    cameras: list[Camera]
    height_m: float
    tracker: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    log_level: int = logging.INFO  # the daemon's; a spawned worker starts without logging


@dataclass
class EpisodeResult:
    """One episode's outcome, as the writer stores it (no pixel in here)."""

    episode_id: int
    camera: str
    start: float  # epoch seconds
    end: float
    status: str  # measured | unmeasurable | too_short | skipped | failed | interrupted
    reason: str | None = None
    quality: float | None = None
    gait: dict[str, Any] = field(default_factory=dict)
    steps: list[dict[str, Any]] = field(default_factory=list)
    strides: list[dict[str, Any]] = field(default_factory=list)


def result_for(episode: Episode, status: str, reason: str | None) -> EpisodeResult:
    """An unmeasured outcome of an episode (too_short, skipped, failed, interrupted)."""
    return EpisodeResult(
        episode_id=episode.id,
        camera=episode.cameras[0],
        start=episode.start,
        end=episode.end,
        status=status,
        reason=reason,
        gait={"duration_s": episode.duration_s},
    )


def _row(item: Any) -> dict[str, Any]:
    if isinstance(item, Mapping):
        return dict(item)
    if is_dataclass(item) and not isinstance(item, type):
        return asdict(item)
    if hasattr(item, "to_dict"):
        return dict(item.to_dict())
    raise TypeError(f"cannot turn a {type(item).__name__} into a step/stride row")


_SIDE = {"left": "L", "right": "R", "l": "L", "r": "R", "L": "L", "R": "R"}
# the row keys of storage, less the sequence number the writer assigns
STEP_KEYS = tuple(k for k in STEP_FIELDS if k != "seq")
STRIDE_KEYS = tuple(k for k in STRIDE_FIELDS if k != "seq")


def step_row(step: Mapping[str, Any]) -> dict[str, Any]:
    """A gait step (``foot``, ``start_s``, ``end_s`` = the heel strike ending it, ...)
    as the storage row (``side``, ``heel_strike_s``, ...); other keys are dropped."""
    row = dict(step)
    out: dict[str, Any] = {k: row.get(k) for k in STEP_KEYS}
    out["side"] = _SIDE.get(str(row.get("foot", row.get("side"))), None)
    if out["heel_strike_s"] is None:
        out["heel_strike_s"] = row.get("end_s")
    return out


def stride_row(stride: Mapping[str, Any]) -> dict[str, Any]:
    """A gait stride (``foot``, ...) as the storage row (``side``, ...)."""
    row = dict(stride)
    out: dict[str, Any] = {k: row.get(k) for k in STRIDE_KEYS}
    out["side"] = _SIDE.get(str(row.get("foot", row.get("side"))), None)
    return out


def measure_episode(episode: Episode, ctx: WorkerContext) -> dict[str, Any]:
    """Track the episode with IPF and measure its gait (runs in a worker process).

    Returns ``{"status", "reason", "gait", "steps", "strides", "quality", "frames_tracked"}``;
    ``status`` is "measured", or "unmeasurable" with the ``reason`` in words.
    """
    from gaitwatch.daemon.offline import log_levelling, log_view_agreement
    from gaitwatch.tracker import Tracker
    from gaitwatch.tracker.tracker import BOUT_MIN_S, camera_centers, measure_bouts

    started = time.monotonic()
    T = episode.frames
    result = Tracker(tracker_config(ctx.tracker)).track(
        lambda: (episode.unpack(i) for i in range(T)),
        ctx.cameras,
        ctx.height_m,
        episode.fps,
        seed=[ctx.seed, episode.id],
    )
    log_levelling(result.levelling, f"episode {episode.id}")
    log_view_agreement(
        result.view_check,
        f"episode {episode.id}",
        "does each [[cameras]] entry name its own calibration_table?",
    )
    points, weights = result.trajectories()
    overlaps = [est.overlap for est in result.estimates if est is not None]
    tracked = len(overlaps)
    views = uniform_views(result.views(), episode.times, episode.fps)
    points, weights = uniform_time(points, weights, episode.times, episode.fps)
    centers = camera_centers(result.cameras)
    bouts = measure_bouts(points, weights, episode.fps, centers, views) if tracked >= 2 else []
    if not bouts:
        return unmeasurable(
            episode,
            f"person lost: tracked in {tracked} of {T} frames, in no stretch of "
            f"{BOUT_MIN_S:g} s or more",
            tracked,
        )
    # one walk is one episode; should tracking gaps have cut it, its longest bout speaks for it
    analysis = max(bouts, key=lambda b: b.last - b.first).gait
    if len(bouts) > 1:
        logger.warning(
            "episode %s: %d walking bouts apart by tracking gaps; measured the longest",
            episode.id, len(bouts),
        )  # fmt: skip
    gait = dict(analysis.parameters)
    quality = gait.get("quality")
    if quality is None or not np.isfinite(quality):
        quality = float(np.clip(np.mean(overlaps) * tracked / T, 0.0, 1.0))
        gait["quality"] = quality
    took = time.monotonic() - started
    lasted = T / episode.fps
    # the worker keeps up with the day's walking only while this ratio stays below 1
    logger.info(
        "episode %s: %d frames (%.1f s) measured in %.1f s, %.2f x real time",
        episode.id, T, lasted, took, took / lasted if lasted > 0 else float("nan"),
    )  # fmt: skip
    verdict = analysis.verdict
    measurable = bool(verdict.get("measurable", True))
    return {
        "status": "measured" if measurable else "unmeasurable",
        "reason": None if measurable else f"gait not measurable: {verdict.get('detail')}",
        "gait": gait,
        "steps": [step_row(_row(s)) for s in analysis.steps],
        "strides": [stride_row(_row(s)) for s in analysis.strides],
        "quality": None,  # carried by gait["quality"]
        "frames_tracked": tracked,
    }


def unmeasurable(episode: Episode, reason: str, tracked: int) -> dict[str, Any]:
    """The payload of an episode whose gait could not be measured, and why."""
    logger.info("episode %s: not measurable: %s", episode.id, reason)
    return {
        "status": "unmeasurable",
        "reason": reason,
        "gait": {"duration_s": episode.duration_s},
        "steps": [],
        "strides": [],
        "quality": None,
        "frames_tracked": tracked,
    }


def _frame_grid(
    times: NDArray[np.float64], fps: float
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The frames' times from the first, and the uniform ``fps`` grid over them; None for the
    grid where the times already lie on it (nothing to resample)."""
    t = np.asarray(times, np.float64) - float(times[0])
    grid = np.arange(0.0, t[-1] + 0.5 / fps, 1.0 / fps)
    if grid.size == t.size and np.allclose(grid, t, atol=0.25 / fps):
        return t, None
    return t, grid


def uniform_time(
    points: dict[str, NDArray[np.float64]],
    weights: NDArray[np.float64],
    times: NDArray[np.float64],
    fps: float,
) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.float64]]:
    """Resample per-frame points (name -> (T, 3)) taken at ``times`` to a uniform ``fps`` grid.

    A live camera whose frames were dropped (the capture queue keeps the newest)
    gives irregular times, but the gait analysis takes a frame rate. Points are
    interpolated linearly between tracked frames; grid instants farther than 1.5
    frame periods from any tracked frame stay NaN (a gap is not invented).
    """
    t, grid = _frame_grid(times, fps)
    if grid is None:
        return points, weights
    tracked = np.isfinite(points["sacrum"][:, 0])
    tt = t[tracked]
    out: dict[str, NDArray[np.float64]] = {}
    if tt.size < 2:
        nan = np.full((grid.size, 3), np.nan)
        return {k: nan.copy() for k in points}, np.zeros(grid.size)
    nearest = np.abs(grid[:, None] - tt[None, :]).min(axis=1)
    far = nearest > 1.5 / fps
    for name, P in points.items():
        Q = np.stack([np.interp(grid, tt, P[tracked, k]) for k in range(3)], axis=1)
        Q[far] = np.nan
        out[name] = Q
    w = np.interp(grid, tt, weights[tracked])
    w[far] = 0.0
    return out, w


def uniform_views(
    views: NDArray[np.float64], times: NDArray[np.float64], fps: float
) -> NDArray[np.float64]:
    """Per-frame camera counts taken at ``times`` on `uniform_time`'s grid: the fewer of the
    two frames around each instant (a stride one camera saw alone in part stays so)."""
    t, grid = _frame_grid(times, fps)
    if grid is None:
        return views
    before = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)  # last t <= g
    after = np.clip(np.searchsorted(t, grid, side="left"), 0, t.size - 1)  # first t >= g
    return np.minimum(views[before], views[after])


EpisodeFn = Callable[[Episode, WorkerContext], dict[str, Any]]


def warm_up_tracker(ctx: WorkerContext) -> Any:
    """Track two frames of a rendered standing figure; returns the last `FrameEstimate`.

    A fresh worker process loads (or, on a fresh install, compiles) the
    tracker's numba kernels on its first frames: half a second from the
    cache, a minute without one. Done here, before the worker says it is
    ready, that cost is not charged to the first episode (which took 1.2x
    its duration instead of 0.9x) nor to its timeout.
    """
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.gait.legs import load_compiled
    from gaitwatch.tracker.pipeline import SequenceTracker  # one frame at a time, no pass
    from gaitwatch.tracker.render import project_capsules, render_mask

    load_compiled()  # the gait's kernel, which the first episode's gait would otherwise compile
    cam0 = ctx.cameras[0]
    w, h = cam0.size
    spot = cam0.floor_point(np.array([0.5 * w, 0.8 * h]))
    if not np.all(np.isfinite(spot)):
        return None  # the first camera sees no floor there: nothing sensible to draw
    model = BodyModel(ctx.height_m)
    q = model.ground(model.neutral(float(spot[0]), float(spot[1])))
    A, B, rA, rB = model.capsules(q)
    masks = [render_mask(*project_capsules(cam, A, B, rA, rB), cam.size) for cam in ctx.cameras]
    tracker = SequenceTracker(
        ctx.cameras, ctx.height_m, tracker_config(ctx.tracker), rng=np.random.default_rng(0)
    )
    tracker.step(masks)
    return tracker.step(masks)


def _worker_main(conn: Connection, ctx: WorkerContext, episode_fn: EpisodeFn) -> None:
    """The worker process: one episode at a time until told to stop (None) or the pipe closes,
    or at once, even mid-episode, when the daemon's process is gone."""
    import os
    import signal

    # SIGINT/SIGTERM go to the whole process group; the main process decides when workers stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = mp.parent_process()
    if parent is not None:
        # Outside systemd nothing reaps a killed daemon's workers, and one mid-episode would
        # track on for a minute: multiprocessing's parent sentinel closes when the parent
        # process dies, whichever thread started this worker (PR_SET_PDEATHSIG would fire
        # when that thread ends).
        def _exit_with_parent(sentinel: int = parent.sentinel) -> None:
            wait([sentinel])
            os.write(2, b"gaitwatch worker: the daemon process is gone; this worker exits\n")
            os._exit(1)

        threading.Thread(target=_exit_with_parent, name="parent-watch", daemon=True).start()
    logging.basicConfig(
        level=ctx.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    if episode_fn is measure_episode:
        try:
            started = time.monotonic()
            warm_up_tracker(ctx)
            took = time.monotonic() - started
            logging.getLogger(__name__).info("tracker warmed up in %.1f s", took)
        except Exception:  # a warm-up problem must not keep the worker from its episodes
            logging.getLogger(__name__).exception("tracker warm-up failed")
    conn.send(("ready", None, None))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        if isinstance(msg, WorkerContext):  # the cameras changed (a walker calibration)
            ctx = msg
            continue
        episode: Episode = msg
        try:
            out = episode_fn(episode, ctx)
            conn.send(("ok", episode.id, out))
        except Exception as exc:  # reported to the main process, recorded as failed
            logging.getLogger(__name__).exception("episode %d failed", episode.id)
            conn.send(("error", episode.id, f"{type(exc).__name__}: {exc}"[:400]))


@dataclass
class _Worker:
    process: Any  # mp.Process (SpawnProcess)
    conn: Connection
    number: int
    ready: bool = False
    episode: Episode | None = None
    since: float = 0.0
    started: float = field(default_factory=time.monotonic)
    ctx_version: int = 0  # the pool's context this worker holds


class WorkerPool:
    """Worker processes fed from a bounded queue of episodes.

    A worker that dies is replaced at once; one that dies within
    ``QUICK_DEATH_S`` of its start (it cannot start at all) is replaced
    with exponential back-off, so a broken install does not spin.

    Parameters
    ----------
    ctx : what every worker needs (cameras, height, tracker tuning).
    on_result : called (from the dispatcher thread) with every `EpisodeResult`;
        it must not block for long (the daemon puts results on the writer's queue).
    count, queue_size, episode_timeout_s : see ``[workers]`` in the config.
    episode_fn : the per-episode computation run in the workers; a module-level
        function (it is pickled by name). Default `measure_episode`.
    """

    QUICK_DEATH_S = 10.0
    START_TIMEOUT_S = 180.0  # a worker not ready by then (stuck importing) is replaced

    def __init__(
        self,
        ctx: WorkerContext,
        on_result: Callable[[EpisodeResult], None],
        *,
        count: int = 1,
        queue_size: int = 4,
        episode_timeout_s: float = 900.0,
        episode_fn: EpisodeFn = measure_episode,
        start_method: str = "spawn",
    ) -> None:
        self.ctx = ctx
        self.on_result = on_result
        self.count = count
        self.queue_size = queue_size
        self.episode_timeout_s = episode_timeout_s
        self.episode_fn = episode_fn
        self._mp: Any = mp.get_context(start_method)  # typeshed's BaseContext lacks Process
        self._pending: deque[Episode] = deque()
        self._workers: list[_Worker] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._accepting = True
        self._thread: threading.Thread | None = None
        self._numbers = 0
        self._ctx_version = 0  # bumped by set_cameras; each worker is sent the new context
        self._respawn: list[float] = []  # when each missing worker may be started again
        self._quick_deaths = 0  # consecutive workers that died soon after starting
        self.replaced = 0
        self.completed = 0
        self.failed = 0
        self.skipped = 0
        # worker seconds spent and walk seconds covered, for /metrics' real-time factor
        self.processing_s = 0.0
        self.processed_media_s = 0.0

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        for _ in range(self.count):
            self._workers.append(self._spawn())
        self._thread = threading.Thread(target=self._dispatch, name="worker-dispatch", daemon=True)
        self._thread.start()

    def _spawn(self) -> _Worker:
        self._numbers += 1
        parent, child = self._mp.Pipe(duplex=True)
        with self._lock:
            ctx, version = self.ctx, self._ctx_version
        proc = self._mp.Process(
            target=_worker_main,
            args=(child, ctx, self.episode_fn),
            name=f"gaitwatch-worker-{self._numbers}",
            daemon=True,
        )
        proc.start()
        child.close()
        logger.info("worker %d started (pid %s)", self._numbers, proc.pid)
        return _Worker(proc, parent, self._numbers, ctx_version=version)

    def set_cameras(self, cameras: list[Camera]) -> None:
        """Measure the episodes assigned from now on with these cameras (a camera calibrated
        from the walker, or refined): each worker gets them before its next episode."""
        with self._lock:
            self.ctx = replace(self.ctx, cameras=list(cameras))
            self._ctx_version += 1

    def stop(self, timeout: float = 20.0) -> None:
        """Accept no more; let queued and running episodes finish within ``timeout`` seconds,
        record the rest ``interrupted``, then end the workers."""
        self._accepting = False
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.busy():
            time.sleep(0.05)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        with self._lock:
            left = list(self._pending)
            self._pending.clear()
            for w in self._workers:
                if w.episode is not None:
                    left.append(w.episode)
                    w.episode = None
        for ep in left:
            self._emit(result_for(ep, "interrupted", "the daemon stopped before it was measured"))
        for w in self._workers:
            self._end(w)
        self._workers.clear()

    def _end(self, w: _Worker) -> None:
        try:
            if w.process.is_alive():
                w.conn.send(None)
        except (OSError, ValueError, BrokenPipeError):
            pass
        w.process.join(timeout=1.0)
        if w.process.is_alive():
            w.process.kill()
            w.process.join(timeout=5.0)
        w.conn.close()

    # -- submitting --------------------------------------------------------------------------

    def submit(self, episode: Episode) -> bool:
        """Queue an episode; never blocks. False when it was recorded skipped instead."""
        reason = None
        with self._lock:
            if not self._accepting:
                reason = "the daemon is stopping"
            elif len(self._pending) >= self.queue_size:
                reason = f"worker queue full ({self.queue_size} episodes waiting)"
            else:
                self._pending.append(episode)
        if reason is not None:
            status = "interrupted" if not self._accepting else "skipped"
            if status == "skipped":
                self.skipped += 1
            logger.warning("episode %d not measured: %s", episode.id, reason)
            self._emit(result_for(episode, status, reason))
            return False
        return True

    def busy(self) -> bool:
        with self._lock:
            return bool(self._pending) or any(w.episode is not None for w in self._workers)

    @property
    def queue_depth(self) -> int:
        with self._lock:
            return len(self._pending)

    def status(self) -> dict[str, Any]:
        """The worker part of /health."""
        with self._lock:
            return {
                "count": self.count,
                "busy": sum(w.episode is not None for w in self._workers),
                "alive": sum(bool(w.process.is_alive()) for w in self._workers),
                "replaced": self.replaced,
                "completed": self.completed,
                "failed": self.failed,
                "skipped": self.skipped,
                "processing_s": round(self.processing_s, 3),
                "processed_media_s": round(self.processed_media_s, 3),
            }

    def worker_pids(self) -> list[int]:
        with self._lock:
            return [int(w.process.pid) for w in self._workers if w.process.pid is not None]

    def busy_pids(self) -> list[int]:
        with self._lock:
            return [int(w.process.pid) for w in self._workers if w.episode is not None]

    # -- the dispatcher thread ---------------------------------------------------------------

    def _emit(self, result: EpisodeResult) -> None:
        try:
            self.on_result(result)
        except Exception:
            logger.exception("storing the result of episode %d failed", result.episode_id)

    def _dispatch(self) -> None:
        while not self._stop.is_set():
            try:
                self._dispatch_once()
            except Exception:  # keep dispatching: one bad message must not stall the pool
                logger.exception("worker dispatcher error")
                time.sleep(0.2)

    def _dispatch_once(self) -> None:
        with self._lock:
            workers = list(self._workers)
        conns = [w.conn for w in workers]
        sentinels = [w.process.sentinel for w in workers]
        if not workers:
            time.sleep(0.1)
        ready = wait(conns + sentinels, timeout=0.1) if workers else []
        for w in workers:
            if w.conn in ready:
                self._receive(w)
        now = time.monotonic()
        for w in workers:
            dead = not w.process.is_alive()
            hung = w.episode is not None and now - w.since > self.episode_timeout_s
            hung = hung or (not w.ready and now - w.started > self.START_TIMEOUT_S)
            if dead or hung:
                self._replace(w, hung=hung and not dead)
        self._respawn_due()
        self._assign()

    def _receive(self, w: _Worker) -> None:
        try:
            kind, episode_id, payload = w.conn.recv()
        except (EOFError, OSError):
            return  # the process died; handled by the liveness check
        if kind == "ready":
            w.ready = True
            return
        with self._lock:
            episode = w.episode
            w.episode = None
        if episode is None or episode.id != episode_id:
            logger.warning("worker %d: result for an episode it was not given", w.number)
            return
        self.processing_s += time.monotonic() - w.since
        self.processed_media_s += episode.duration_s
        if kind == "ok":
            self.completed += 1
            status = str(payload.get("status", "measured"))
            self._emit(
                replace(
                    result_for(episode, status, payload.get("reason")),
                    gait=dict(payload.get("gait", {})),
                    steps=list(payload.get("steps", [])),
                    strides=list(payload.get("strides", [])),
                    quality=payload.get("quality"),
                )
            )
        else:
            self.failed += 1
            self._emit(result_for(episode, "failed", f"tracking failed: {payload}"))

    def _replace(self, w: _Worker, *, hung: bool) -> None:
        if hung:
            logger.error(
                "worker %d hung on episode %s: killing it", w.number, w.episode and w.episode.id
            )
            w.process.kill()
        w.process.join(timeout=5.0)
        code = w.process.exitcode
        with self._lock:
            episode = w.episode
            w.episode = None
        if episode is not None:
            self.failed += 1
            if hung:
                reason = f"worker hung: no result within {self.episode_timeout_s:g} s"
            else:
                reason = f"worker process died (exit code {code})"
            self._emit(result_for(episode, "failed", reason))
        w.conn.close()
        with self._lock:
            self._workers.remove(w)
        if self._stop.is_set():
            return
        # back-off for a worker that cannot even start (a broken install): 1, 2, 4 ... 60 s
        quick = time.monotonic() - w.started < self.QUICK_DEATH_S and not hung
        self._quick_deaths = self._quick_deaths + 1 if quick else 0
        delay = min(60.0, 2.0 ** (self._quick_deaths - 1)) if quick else 0.0
        logger.warning(
            "worker %d ended (exit code %s); a new one starts in %.0f s", w.number, code, delay
        )
        self._respawn.append(time.monotonic() + delay)

    def _respawn_due(self) -> None:
        now = time.monotonic()
        due = [t for t in self._respawn if t <= now]
        if not due or self._stop.is_set():
            return
        self._respawn = [t for t in self._respawn if t > now]
        for _ in due:
            new = self._spawn()
            self.replaced += 1
            with self._lock:
                self._workers.append(new)

    def _assign(self) -> None:
        while True:
            with self._lock:
                idle = [w for w in self._workers if w.ready and w.episode is None]
                if not idle or not self._pending:
                    return
                w = idle[0]
                episode = self._pending.popleft()
                w.episode = episode
                w.since = time.monotonic()
                ctx = self.ctx if w.ctx_version != self._ctx_version else None
                w.ctx_version = self._ctx_version
            try:
                if ctx is not None:
                    w.conn.send(ctx)
                w.conn.send(episode)
            except (OSError, BrokenPipeError, ValueError):
                logger.warning("worker %d: could not send episode %d", w.number, episode.id)
                # the liveness check on the next round records it failed and replaces the worker
