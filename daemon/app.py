"""The daemon: cameras -> segmentation -> episodes -> worker pool -> SQLite -> REST API.

`Daemon` follows Frigate's app object: ordered ``init_*`` steps (config
already validated), ``start_*`` steps, and one explicit `Daemon.stop` that
stops capture, lets in-flight episodes finish within ``workers.stop_timeout_s``
(the rest recorded ``interrupted``), writes every result, stops the API and
closes the database. Threads of the main process: one capture thread per
camera, one pipeline thread (pairing, segmentation, episode detection), the
worker dispatcher, the database writer, the API server and a scheduler
(nightly report, retention, systemd watchdog). Tracking runs in worker
processes.

Files the daemon creates: the database (and SQLite's -wal/-shm beside it),
the API token file and, for a camera with no calibration file, its walker
calibration TOML beside the database (`auto_calibration`). Nothing else; no
frame, image or silhouette is ever written (logs hold counts and times only).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from datetime import date, datetime, timedelta
from datetime import time as dtime
from importlib import metadata
from typing import Any
from zoneinfo import ZoneInfo

import cv2
import numpy as np

from gaitwatch.daemon import journal, systemd
from gaitwatch.daemon.auto_calibration import AutoCalibration
from gaitwatch.daemon.capture import (
    ENDED,
    ERROR,
    RECONNECTING,
    RUNNING,
    STARTING,
    CameraCapture,
    FramePairer,
    FrameQueue,
    OpenCVSource,
)
from gaitwatch.daemon.config import RuntimeConfig
from gaitwatch.daemon.episodes import Episode, EpisodeDetector
from gaitwatch.daemon.workers import (
    EpisodeFn,
    EpisodeResult,
    WorkerContext,
    WorkerPool,
    measure_episode,
    result_for,
    tracker_config,
)
from gaitwatch.daemon.writer import ResultWriter
from gaitwatch.tracker.silhouette import SilhouetteExtractor

logger = logging.getLogger(__name__)

FRAME_QUEUE_SIZE = 8  # per camera: a few frames of slack for the pipeline thread


def _version() -> str:
    try:
        return metadata.version("gaitwatch")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def _local_tz(name: str | None) -> ZoneInfo | Any:
    if name:
        return ZoneInfo(name)
    return datetime.now().astimezone().tzinfo


#: The end of a walk whose camera stopped delivering frames, and what its row then says.
CAMERA_LOST = "camera lost"
CUT_BY_CAMERA = " (cut short: the camera stopped delivering frames)"


class Daemon:
    """The running service. ``Daemon(runtime).start()``, later ``stop()``.

    Parameters
    ----------
    runtime : the validated configuration with its calibrated cameras.
    episode_fn : the per-episode computation of the workers (default: IPF tracking
        and gait analysis); a module-level function, for tests that need one.
    start_method : multiprocessing start method of the workers.
    """

    def __init__(
        self,
        runtime: RuntimeConfig,
        *,
        episode_fn: EpisodeFn = measure_episode,
        start_method: str = "spawn",
    ) -> None:
        self.runtime = runtime
        self.config = runtime.config
        self.episode_fn = episode_fn
        self.start_method = start_method
        self.stop_event = threading.Event()
        self.tz = _local_tz(self.config.reports.timezone)
        self.database: Any = None
        self.token: str | None = None
        self.api: Any = None
        self.writer: ResultWriter | None = None
        self.pool: WorkerPool | None = None
        self.captures: list[CameraCapture] = []
        self.queues: list[FrameQueue] = []
        self.extractors: list[SilhouetteExtractor] = []
        self.detector: EpisodeDetector | None = None
        # cameras with no calibration file are calibrated from the walks (auto_calibration)
        self.calibration = AutoCalibration(self.config, runtime.cameras)
        self._threads: list[threading.Thread] = []
        self._pipeline_done = threading.Event()
        self.pairer: FramePairer | None = None
        self._flushed = False
        self._stopped = False
        self.episodes_seen = 0
        self.frames_processed = 0
        self.started_at: float | None = None
        self.exit_status = 0  # what `gaitwatch run` exits with after stop()

    # -- init steps --------------------------------------------------------------------------

    def init_storage(self) -> None:
        from gaitwatch.storage.db import check_writable, open_database

        path = self.config.storage.database
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        check_writable(path)  # SQLite would open it read-only and fail every write later
        self.database = open_database(path)
        logger.info("database %s open", path)

    def init_token(self) -> None:
        if not self.config.api.enabled:
            return
        from gaitwatch.api.token import load_or_create_token

        path = self.config.api.token_file
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        self.token = load_or_create_token(path)

    def init_writer(self) -> None:
        journal_file = journal.journal_path(self.config.storage.database)
        held = journal.load(journal_file)
        if held:
            logger.warning(
                "%d result(s) a previous run could not store are written first (from %s)",
                len(held),
                journal_file,
            )
        self.writer = ResultWriter(self.database, journal_file=journal_file, held=held)

    def init_workers(self) -> None:
        tracker = dict(self.config.workers.tracker)
        tracker_config(tracker)  # refuse a bad [workers.tracker] here, not in a worker
        ctx = WorkerContext(
            cameras=self.calibration.cameras,
            height_m=self.config.person.height_m,
            tracker=tracker,
            log_level=logging.getLogger().getEffectiveLevel(),
        )
        wc = self.config.workers
        self.pool = WorkerPool(
            ctx,
            self._on_result,
            count=wc.count,
            queue_size=wc.queue_size,
            episode_timeout_s=wc.episode_timeout_s,
            episode_fn=self.episode_fn,
            start_method=self.start_method,
        )

    def init_capture(self) -> None:
        params = self.config.segmentation.params()
        # synchronised video files share one time origin, so frame i of each pairs exactly
        epoch = time.time()
        for i, cam_cfg in enumerate(self.config.cameras):
            q = FrameQueue(FRAME_QUEUE_SIZE)
            self.queues.append(q)
            source = OpenCVSource(cam_cfg.source)
            self.captures.append(
                CameraCapture(
                    i,
                    cam_cfg.name,
                    source,
                    q,
                    pace=cam_cfg.pace,
                    loop=cam_cfg.loop,
                    fps=cam_cfg.fps,
                    clock=time.time if source.live else (lambda: epoch),
                )
            )
            self.extractors.append(SilhouetteExtractor(params))
        self.detector = EpisodeDetector(
            self.calibration.cameras,
            self.config.episodes,
            names=[c.name for c in self.config.cameras],
        )

    def init_api(self) -> None:
        if not self.config.api.enabled:
            return
        from gaitwatch.api.app import LOOPBACK_HOSTS, create_app
        from gaitwatch.api.server import ApiServer

        assert self.token is not None  # init_token ran
        api = self.config.api
        app = create_app(
            database=self.database,
            token=self.token,
            health=self.health,
            allowed_hosts=None if api.allow_remote else LOOPBACK_HOSTS,
        )
        self.api = ApiServer(app, api.host, api.port, allow_remote=api.allow_remote)

    # -- start -------------------------------------------------------------------------------

    def start(self) -> None:
        """Run every init and start step in order; on failure, undo what was started."""
        try:
            self.init_storage()
            self.init_token()
            self.init_writer()
            self.init_workers()
            self.init_capture()
            self.init_api()
            assert self.writer is not None and self.pool is not None
            self.writer.start()
            self.pool.start()
            self.calibration.start(
                put=self.writer.put, submit=self.pool.submit, set_cameras=self.pool.set_cameras
            )
            for c in self.captures:
                c.start()
            self._start_thread("pipeline", self._pipeline)
            if self.api is not None:
                self.api.start()
                logger.info("API on %s (token in %s)", self.api.url, self.config.api.token_file)
            self._start_thread("scheduler", self._scheduler)
        except BaseException:
            self.stop()
            raise
        self.started_at = time.time()
        systemd.notify("READY=1", f"STATUS={self.status_line()}")
        logger.info(
            "gaitwatch started: %d camera(s), %d worker(s)", len(self.captures), self.pool.count
        )

    def _start_thread(self, name: str, target: Callable[[], None]) -> None:
        t = threading.Thread(target=target, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    # -- the pipeline thread -----------------------------------------------------------------

    def _pipeline(self) -> None:
        try:
            self._pipeline_loop()
        except Exception:
            logger.exception("pipeline thread failed")
        finally:
            self._pipeline_done.set()

    def _pipeline_loop(self) -> None:
        assert self.detector is not None
        pairer = self.pairer = FramePairer(self.queues, tolerance=self._pair_tolerance())
        while not self.stop_event.is_set():
            frames = pairer.next(timeout=0.1)
            if frames is None:
                if all(c.finished for c in self.captures) and not any(len(q) for q in self.queues):
                    if not self._flushed:
                        self._flushed = True
                        self._dispatch(self.detector.flush("ended"))
                    if self.stop_event.wait(0.2):
                        break
                elif self.detector.in_episode and (lost := self._cameras_lost()):
                    # a camera stopped delivering mid-walk: the walk ends at its last frame
                    # and is offered now, not held until the camera is back (or lost with
                    # the daemon)
                    logger.warning(
                        "camera %s stopped delivering frames during a walk: the walk ends at "
                        "its last frame",
                        ", ".join(lost),
                    )
                    self._dispatch(self.detector.flush(CAMERA_LOST))
                continue
            masks, infos = [], []
            sizes = [(f.image.shape[1], f.image.shape[0]) for f in frames]
            cams = self.calibration.detector_cameras(sizes, self.detector)
            for f, ext, cam in zip(frames, self.extractors, cams, strict=True):
                m = ext.apply(f.image)
                if (m.shape[1], m.shape[0]) != tuple(cam.size):
                    # the calibration's resolution is what the tracker projects into
                    m = (
                        cv2.resize(
                            m.view(np.uint8), tuple(cam.size), interpolation=cv2.INTER_NEAREST
                        )
                        > 0
                    )
                masks.append(m)
                infos.append(ext.last)
            self.frames_processed += 1
            self._dispatch(self.detector.update(frames[0].t, masks, infos))
        # the daemon stops: the episode being captured ends here and is measured if time allows
        self._dispatch(self.detector.flush("shutdown"))

    def _cameras_lost(self) -> list[str]:
        """The cameras down (reconnecting, or failed) with none of their frames left to pair."""
        return [
            c.camera_name
            for c, q in zip(self.captures, self.queues, strict=True)
            if c.state in (RECONNECTING, ERROR) and not len(q)
        ]

    def _pair_tolerance(self) -> float:
        fps = [c.fps for c in self.config.cameras if c.fps] or [20.0]
        return 0.5 / max(fps)

    def _dispatch(self, episodes: list[Episode]) -> None:
        assert self.pool is not None and self.writer is not None
        for ep in episodes:
            self.episodes_seen += 1
            if ep.duration_s < self.config.episodes.min_duration_s or ep.frames < 3:
                self.writer.put(
                    result_for(
                        ep,
                        "too_short",
                        f"walk of {ep.duration_s:.1f} s, shorter than "
                        f"min_duration_s = {self.config.episodes.min_duration_s:g}"
                        + (CUT_BY_CAMERA if ep.end_reason == CAMERA_LOST else ""),
                    )
                )
                continue
            # its row now, processing: should the daemon be killed, it is found interrupted
            self.writer.queued(result_for(ep, "processing", None))
            if not self.calibration.take(ep):  # an uncalibrated camera's walk calibrates it
                self.pool.submit(ep)

    def _on_result(self, result: EpisodeResult) -> None:
        assert self.writer is not None
        self.writer.put(result)

    # -- the scheduler thread: nightly report, retention, watchdog ---------------------------

    def _scheduler(self) -> None:
        interval = systemd.watchdog_interval()
        ping = min(interval / 2, 5.0) if interval else 5.0
        self._nightly(catch_up_only=True)
        next_report = self._next_nightly(datetime.now(self.tz))
        while not self.stop_event.wait(ping):
            if interval and self.healthy_threads():
                systemd.notify("WATCHDOG=1", f"STATUS={self.status_line()}")
            now = datetime.now(self.tz)
            if now >= next_report:
                self._nightly(catch_up_only=False)
                next_report = self._next_nightly(now)

    def _next_nightly(self, now: datetime) -> datetime:
        at: dtime = self.config.reports.at
        candidate = datetime.combine(now.date(), at, tzinfo=self.tz)
        if candidate <= now:
            candidate = datetime.combine(now.date() + timedelta(days=1), at, tzinfo=self.tz)
        return candidate

    def _nightly(self, *, catch_up_only: bool) -> None:
        """Reports for every finished day without one (catch-up after downtime), then retention."""
        assert self.writer is not None
        tz = self.tz
        retention_days = self.config.storage.retention_days

        def job(session: Any) -> None:
            from gaitwatch.storage.reports import catch_up_reports

            yesterday: date = datetime.now(tz).date() - timedelta(days=1)
            catch_up_reports(session=session, until=yesterday, tz=tz)
            if not catch_up_only:
                from gaitwatch.storage.retention import apply_retention

                apply_retention(
                    session=session, now=datetime.now(tz), tz=tz, retention_days=retention_days
                )

        self.writer.call(job)

    # -- health ------------------------------------------------------------------------------

    def healthy_threads(self) -> bool:
        """The pipeline and the writer run, and the writer can write: else no watchdog ping,
        so systemd restarts a daemon whose results would only pile up."""
        alive = all(t.is_alive() for t in self._threads if t.name == "pipeline")
        return (
            alive
            and self.writer is not None
            and self.writer.is_alive()
            and self.writer.failing is None
        )

    def problems(self) -> list[str]:
        """Why ``/health`` says degraded, one sentence each (no gait data)."""
        out = []
        if self.writer is not None:
            if self.writer.failing is not None:
                out.append(f"{self.writer.failing}; {self.writer.held()} result(s) held")
            out.extend(self.writer.notices)
            if self.writer.dropped:
                out.append(f"{self.writer.dropped} result(s) dropped past the held limit")
            if self.writer.ident is not None and not self.writer.is_alive():
                out.append("the database writer thread stopped")
        if any(t.name == "pipeline" and not t.is_alive() for t in self._threads):
            out.append("the pipeline thread stopped")
        for c in self.captures:
            if c.state == ENDED and c.stats.truncated:
                out.append(f"camera {c.camera_name}: {c.stats.last_error}")
        out.extend(self.calibration.problems())
        return out

    def health(self) -> dict[str, Any]:
        """The /health body: camera states, fps, queue depth, workers; no gait data."""
        cams = []
        for i, c in enumerate(self.captures):
            st = c.status()
            if st["state"] == STARTING:
                st["state"] = RECONNECTING  # not delivering yet
            st["calibration"] = self.calibration.health(i)
            cams.append(st)
        pool = self.pool.status() if self.pool is not None else {"alive": 0, "count": 0}
        problems = self.problems()
        degraded = (
            any(c["state"] in (ERROR, RECONNECTING) for c in cams)
            or pool["alive"] < pool["count"]
            or not self.healthy_threads()
            or bool(problems)
        )
        return {
            "status": "degraded" if degraded else "ok",
            "problems": problems,
            "storage": self.writer.status() if self.writer is not None else None,
            "version": _version(),
            "cameras": cams,
            "queue_depth": self.pool.queue_depth if self.pool is not None else 0,
            "workers": pool["alive"],
            "worker_pool": pool,
            "episodes_seen": self.episodes_seen,
            "frames_processed": self.frames_processed,
            # frames of one camera dropped for want of another's at the same time
            "frames_unpaired": self.pairer.unpaired if self.pairer is not None else 0,
        }

    def status_line(self) -> str:
        states = ", ".join(f"{c.camera_name} {c.state}" for c in self.captures)
        depth = self.pool.queue_depth if self.pool is not None else 0
        return f"{states}; {self.episodes_seen} episodes; queue {depth}"

    def idle(self) -> bool:
        """True when every source has finished and every episode has been stored."""
        return (
            all(c.state in (ENDED, ERROR) for c in self.captures)
            and self._flushed
            and self.pool is not None
            and not self.calibration.busy()
            and not self.pool.busy()
            and self.writer is not None
            and self.writer.pending() == 0
            and not any(c.state == RUNNING for c in self.captures)
        )

    def wait_idle(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.idle():
                time.sleep(0.2)  # the writer may still be inside its last transaction
                if self.idle():
                    return True
            if self.stop_event.wait(0.1):
                return False
        return False

    # -- stop --------------------------------------------------------------------------------

    def stop(self) -> None:
        """Stop everything in order; safe to call twice and after a failed start."""
        if self._stopped:
            return
        self._stopped = True
        systemd.notify("STOPPING=1")
        logger.info("gaitwatch stopping")
        for c in self.captures:
            c.stop()
        for c in self.captures:
            if c.ident is not None:
                c.join(timeout=5.0)
        self.stop_event.set()
        for t in self._threads:
            t.join(timeout=10.0)
        self.calibration.stop()  # before the pool: the walk completing a calibration is measured
        if self.pool is not None:
            self.pool.stop(timeout=self.config.workers.stop_timeout_s)
        if self.writer is not None and self.writer.ident is not None:
            self.writer.stop(timeout=30.0)
            if self.writer.held():
                self.exit_status = 1  # systemd (Restart=on-failure) starts again and writes them
        if self.api is not None:
            try:
                self.api.stop()
            except Exception:
                logger.exception("stopping the API failed")
        if self.database is not None:
            self.database.close()
            self.database = None
        logger.info("gaitwatch stopped")
