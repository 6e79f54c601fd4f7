"""The daemon's calibration of a camera that has no calibration file, from the walks it sees.

A ``[[cameras]]`` entry without ``calibration`` is not refused: the daemon
calibrates it from the person walking by (`tracker.walker_calibration`, the
person's ``[person] height_m`` as the yardstick). Until then:

- the episode detector places the walker with an **image-plane stand-in**
  (`StandIn`): pixels scaled by the walker's own image height, so a walk is
  found without knowing the camera (walking speed and apparent height are
  then rough, which is all the detector needs); nothing is measured with it;
- each episode's silhouettes are read into outlines (convex hulls, numbers
  only, in memory) on a thread of their own; a walk that cannot calibrate
  (cut, too short, straight at the camera) is left out with its reason; the
  usable ones are pooled (`walker_calibration.pool_outlines`);
- a walk whose feet the image cuts (a phone on a shelf: no floor point) is
  calibrated alone by the body model (`walker_cut.calibrate_cut_walker`: the
  verticals from the head-axis lines, the height from the `Tracker`'s fit over
  a grid of camera heights) in a process of its own (spawned for the walk: the
  tracker's minute of CPU stays out of the capture's process; the episode's
  bit-packed silhouettes go to it through a pipe, in memory, and only numbers
  come back); such walks' cameras are combined (`walker_cut.combine_walks`:
  weighted by each walk's own sigma, the part all walks share kept);
- an episode stored before the camera is calibrated gets status
  ``unmeasurable`` and the reason ``camera not yet calibrated (calibrating
  from walkers: k of n episodes)``, never a made-up number. The walk that
  completes the calibration is measured with it.

Once ``[walker_calibration] min_episodes`` usable walks pool (or, the feet
cut, combine) to a calibration as tight as `analyze` asks of one
(`MAX_SIGMA_HEIGHT_M`, `MAX_SIGMA_ANGLE_DEG`),
it is written atomically (temporary file, then rename; numbers only) to
``walker-calibration-NAME.toml`` beside the database, in the spec's
calibration TOML with a ``[metadata]`` table (episodes used, uncertainty),
logged in words, given to the workers and to the detector, and shown in
``/health`` with the method that made it (head-foot lines, or the body model
with the feet cut) and whether the focal length was given or assumed. Later
walks refine it (the pool recomputed, the cut walks combined again) up to
``max_episodes``; where both kinds of walk calibrate, the tighter camera
height is used. A restart reuses the stored file; its pool is not stored
(only the camera is), so after a restart new walks replace it once they
outnumber the walks it was made from. A calibration file named in the config
(a board calibration) always wins over the walker's.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import queue
import threading
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

# the looseness `gaitwatch analyze` refuses in a walker calibration (one sigma), here too
from gaitwatch.daemon.commands.analyze import MAX_SIGMA_ANGLE_DEG, MAX_SIGMA_HEIGHT_M
from gaitwatch.daemon.config import CameraConfig, DaemonConfig
from gaitwatch.daemon.episodes import Episode
from gaitwatch.daemon.workers import EpisodeResult, result_for
from gaitwatch.storage.models import REASON_MAX
from gaitwatch.tracker import walker_cut
from gaitwatch.tracker.camera import CalibrationError, Camera, parse_calibration
from gaitwatch.tracker.walker_calibration import (
    Outlines,
    WalkerCalibration,
    calibrate_outlines,
    focal_length,
    pool_outlines,
    pose_angles,
    silhouette_outlines,
)

logger = logging.getLogger(__name__)

#: The stand-in's guess before any walk: the walker's image is this share of the frame's
#: height (a person 0.31-0.91 of it then reads 0.9-2.6 m tall, the detector's range).
STAND_IN_PERSON_FRACTION = 0.6
CALIBRATED_BY = "gaitwatch daemon (walker)"
#: Frames the body model fits at each camera height for a walk whose feet the image cuts
#: (`walker_cut.TRACK_FRAMES`, as `analyze` does); read when a walk is calibrated.
CUT_TRACK_FRAMES = walker_cut.TRACK_FRAMES


class Interrupted(Exception):
    """The daemon stopped while a walk was being calibrated from."""


def state_file(database: Path, name: str) -> Path:
    """Where the walker calibration of camera ``name`` is kept: beside the database."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name) or "camera"
    return database.parent / f"walker-calibration-{safe}.toml"


@dataclass(frozen=True)
class StandIn(Camera):
    """An image-plane stand-in for an uncalibrated camera, for the episode detector only.

    The floor point of pixel (u, v) is ``s (u, -v, 0)`` and a point z metres
    above it is drawn ``z / s`` rows higher, s metres per pixel: a silhouette
    of p rows then reads ``p s`` metres tall wherever it stands, and moving its
    own height across the image is moving that height. s is the walker's
    height over their image height (`STAND_IN_PERSON_FRACTION` of the frame
    until a walk has been seen). The tracker never sees this camera.
    """

    metres_per_px: float = 0.01

    def floor_point(
        self, uv: NDArray[np.floating[Any]], height: float = 0.0
    ) -> NDArray[np.float64]:
        p = np.asarray(uv, np.float64)
        s = self.metres_per_px
        return np.stack([s * p[..., 0], -s * p[..., 1], np.full(p.shape[:-1], height)], axis=-1)

    def project(self, X: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        P = np.asarray(X, np.float64)
        s = self.metres_per_px
        return np.stack([P[..., 0] / s, -(P[..., 1] + P[..., 2]) / s], axis=-1)


def stand_in(base: Camera, size: tuple[int, int], metres_per_px: float) -> StandIn:
    """The stand-in of a camera for frames of ``size`` (width, height)."""
    return StandIn(base.name, size, base.K, base.dist, base.rvec, base.tvec, base.table,
                   metres_per_px=metres_per_px)  # fmt: skip


@dataclass
class CameraState:
    """Where one camera's calibration comes from, and how far the walker's has got."""

    index: int
    config: CameraConfig
    camera: Camera  # calibrated, or the config's nominal placeholder
    source: str | None  # "board" (the file the config names), "walker", None (calibrating)
    file: Path | None
    episodes_used: int = 0  # walks the current calibration was made from
    result: WalkerCalibration | None = None
    stored: dict[str, Any] = field(default_factory=dict)  # [metadata] of a stored file
    pool: list[Outlines] = field(default_factory=list)  # this run's usable walks
    cuts: list[WalkerCalibration] = field(default_factory=list)  # this run's feet-cut walks
    reason: str | None = None  # why the last walk did not calibrate (or refine)
    metres_per_px: float | None = None  # the stand-in's scale, from the walks seen
    stand_in: StandIn | None = None  # the detector's camera until calibrated

    @property
    def calibrated(self) -> bool:
        return self.source is not None


class AutoCalibration:
    """The walker calibration of the cameras that have no calibration file.

    Parameters
    ----------
    config : the daemon's validated configuration.
    cameras : the runtime cameras (placeholders for those without a file).
    """

    def __init__(self, config: DaemonConfig, cameras: Sequence[Camera]) -> None:
        self.config = config
        self.height_m = config.person.height_m
        self.min_episodes = config.walker_calibration.min_episodes
        self.max_episodes = config.walker_calibration.max_episodes
        self.timeout_s = config.workers.episode_timeout_s  # a walk calibrated longer: given up
        self.states = [self._initial(i, c, cam) for i, (c, cam) in
                       enumerate(zip(config.cameras, cameras, strict=True))]  # fmt: skip
        # each walk with whether the daemon measures it (decided once, when it was taken)
        self._queue: queue.Queue[tuple[Episode, bool]] = queue.Queue()
        self._busy = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._put: Callable[[EpisodeResult], None] | None = None
        self._submit: Callable[[Episode], object] | None = None
        self._set_cameras: Callable[[list[Camera]], None] | None = None

    # -- start-up ----------------------------------------------------------------------------

    def _initial(self, i: int, c: CameraConfig, cam: Camera) -> CameraState:
        path = state_file(self.config.storage.database, c.name)
        if c.calibration is not None:
            if path.exists():
                logger.info(
                    "camera %s: the calibration file %s replaces the walker calibration in %s",
                    c.name, c.calibration, path,
                )  # fmt: skip
            return CameraState(i, c, cam, "board", c.calibration)
        state = CameraState(i, c, cam, None, None)
        stored = self._load(path, c)
        if stored is not None:
            state.camera, state.stored = stored
            state.source, state.file = "walker", path
            state.episodes_used = int(state.stored.get("episodes_used", 1))
            logger.info(
                "camera %s: the walker calibration stored in %s (%d walk(s)) is used: %s",
                c.name, path, state.episodes_used, _words(state.camera, state.stored),
            )  # fmt: skip
        else:
            logger.info(
                "camera %s has no calibration: its first %d walk(s) calibrate it (the person's "
                "height, %.2f m, as the yardstick)",
                c.name, self.min_episodes, self.height_m,
            )  # fmt: skip
        return state

    def _load(self, path: Path, c: CameraConfig) -> tuple[Camera, dict[str, Any]] | None:
        """A stored walker calibration, or None (absent, unreadable, another person's)."""
        if not path.exists():
            return None
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
            cam = parse_calibration(doc)[0]
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, CalibrationError) as exc:
            logger.warning("camera %s: %s cannot be read (%s); calibrating anew", c.name, path, exc)
            return None
        meta = doc.get("metadata", {})
        told = meta.get("walker_height_m")
        if not isinstance(told, (int, float)) or abs(float(told) - self.height_m) > 0.005:
            # the camera's height scales with the walker's: another height, another camera
            logger.warning(
                "camera %s: %s was made for a walker of %s m, and [person] height_m is %.2f: "
                "calibrating anew", c.name, path, told, self.height_m,
            )  # fmt: skip
            return None
        return cam, dict(meta)

    def start(
        self,
        *,
        put: Callable[[EpisodeResult], None],
        submit: Callable[[Episode], object],
        set_cameras: Callable[[list[Camera]], None],
    ) -> None:
        """Start the calibration thread; results go to ``put``, episodes to measure to
        ``submit``, new cameras to ``set_cameras`` (the worker pool's)."""
        self._put, self._submit, self._set_cameras = put, submit, set_cameras
        if any(s.config.calibration is None for s in self.states):
            self._thread = threading.Thread(
                target=self._run, name="walker-calibration", daemon=True
            )
            self._thread.start()

    # -- what the daemon asks ----------------------------------------------------------------

    @property
    def cameras(self) -> list[Camera]:
        """The cameras to measure with (placeholders where not yet calibrated)."""
        return [s.camera for s in self.states]

    def detector_cameras(self, sizes: Sequence[tuple[int, int]], detector: Any) -> list[Camera]:
        """The cameras for this frame set of ``sizes`` (width, height): calibrated ones, or the
        stand-in at the frame's size. Between walks, the detector is switched to them (its
        ``cameras`` and ``sizes``; during a walk it keeps what the walk started with)."""
        cams = self._wanted(sizes)
        if detector is None:
            return cams
        changed = any(a is not b for a, b in zip(detector.cameras, cams, strict=True))
        if changed and not detector.in_episode:
            detector.cameras = cams
            detector.sizes = [c.size for c in cams]
        return list(detector.cameras)

    def _wanted(self, sizes: Sequence[tuple[int, int]]) -> list[Camera]:
        out: list[Camera] = []
        for s, size in zip(self.states, sizes, strict=True):
            if s.calibrated:
                out.append(s.camera)
                continue
            scale = s.metres_per_px or self.height_m / (STAND_IN_PERSON_FRACTION * size[1])
            old = s.stand_in
            if old is None or old.size != tuple(size) or old.metres_per_px != scale:
                # only this (the pipeline) thread writes stand_in; s.camera is the calibrator's
                s.stand_in = old = stand_in(s.camera, (int(size[0]), int(size[1])), scale)
            out.append(old)
        return out

    def take(self, episode: Episode) -> bool:
        """Whether the calibration takes this episode (its camera is not calibrated yet; it
        stores its result, or measures it once calibrated). A walk that may still refine a
        walker calibration is read too, and False returned: the daemon measures it."""
        s = self.states[0]  # a walker calibration is for a lone camera (config.walker_problems)
        if s.config.calibration is not None:
            return False
        seen = max(s.episodes_used, len(s.pool), len(s.cuts))
        refining = s.source == "walker" and seen < self.max_episodes
        measured = s.calibrated  # read once: the calibration thread may calibrate it meanwhile
        if measured and not refining:
            return False
        with self._lock:
            self._busy += 1
        # the walk remembers who measures it: one taken before the camera was calibrated is
        # measured by this thread once it is, even if another walk calibrated it meanwhile
        self._queue.put((episode, measured))
        return not measured

    def busy(self) -> bool:
        """Episodes are still being read or calibrated from."""
        with self._lock:
            return self._busy > 0

    def health(self, index: int) -> dict[str, Any]:
        """The ``calibration`` object of camera ``index`` in /health (no gait data)."""
        s = self.states[index]
        out: dict[str, Any] = {
            "source": s.source,
            "state": "calibrated" if s.calibrated else "calibrating",
            "file": str(s.file) if s.file is not None else None,
            "episodes_used": s.episodes_used if s.config.calibration is None else None,
            "episodes_needed": self.min_episodes if s.config.calibration is None else None,
            "camera_height_m": None,
            "tilt_deg": None,
            "roll_deg": None,
            "sigma": None,
            "method": None,
            "focal_source": None,
            "reason": s.reason,
        }
        if s.calibrated:
            tilt, roll = pose_angles(s.camera)
            out.update(camera_height_m=round(float(s.camera.center[2]), 4),
                       tilt_deg=round(tilt, 3), roll_deg=round(roll, 3))  # fmt: skip
        if s.source == "walker":
            out["sigma"] = _sigma(s.result, s.stored)
            # how it was made: "head-foot lines", or "body model" (the feet cut); the focal
            # length "given", "estimated" or "assumed" (a phone's view)
            for key in ("method", "focal_source"):
                value = getattr(s.result, key) if s.result is not None else s.stored.get(key)
                out[key] = value or None  # a file stored before these were kept: unknown
        return out

    def problems(self) -> list[str]:
        """A sentence per camera not yet calibrated: /health is degraded, nothing is measured."""
        return [
            f"camera {s.config.name}: {self._pending_reason(s)}"
            + (f"; last walk: {s.reason}" if s.reason else "")
            for s in self.states
            if not s.calibrated
        ]

    def _pending_reason(self, s: CameraState) -> str:
        return (
            f"camera not yet calibrated (calibrating from walkers: "
            f"{max(len(s.pool), len(s.cuts))} of {self.min_episodes} episodes)"
        )

    # -- the calibration thread --------------------------------------------------------------

    def stop(self, timeout: float = 30.0) -> None:
        """Finish the walk being read, record the waiting ones interrupted, end the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout)
        while True:
            try:
                ep, measured = self._queue.get_nowait()
            except queue.Empty:
                break
            if not measured and self._put is not None:
                self._put(
                    result_for(ep, "interrupted", "the daemon stopped before it was measured")
                )
            self._done()

    def _done(self) -> None:
        with self._lock:
            self._busy -= 1

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ep, measured = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                self._episode(ep, measured)
            except Interrupted as exc:
                logger.info("walker calibration of episode %d: %s", ep.id, exc)
                if not measured and self._put is not None:
                    self._put(result_for(ep, "interrupted", str(exc)))
            except Exception:  # one bad walk must not end the calibration of the others
                logger.exception("walker calibration of episode %d failed", ep.id)
                if not measured and self._put is not None:
                    self._put(result_for(ep, "failed", "the walker calibration failed on it"))
            finally:
                self._done()

    def _episode(self, ep: Episode, measured: bool) -> None:
        """Read one walk into the pool; store or measure it unless the daemon measures it."""
        s = self.states[0]
        was = measured
        size = ep.sizes[0]
        outlines = silhouette_outlines((ep.unpack(i)[0] for i in range(ep.frames)), size)
        if outlines.hulls:
            rows = [float(np.ptp(h[:, 1])) for h in outlines.hulls]
            s.metres_per_px = self.height_m / float(np.median(rows))
        alone = self._calibrate(outlines, size, s)
        refusal = alone.refusal
        if refusal is None:
            s.pool.append(outlines)
            self._pooled(s, size)
        elif alone.feet_cut:  # no floor point: the body model's fit gives the height
            refusal = self._cut(ep, s)
        else:
            s.reason = f"episode {ep.id}: {refusal}"
            logger.info("camera %s: walk of episode %d does not calibrate it: %s",
                        s.config.name, ep.id, refusal)  # fmt: skip
        if was:
            return  # the daemon measures it already
        assert self._put is not None and self._submit is not None
        if s.calibrated:
            self._submit(ep)  # the walk that completed the calibration is measured with it
        else:
            reason = self._pending_reason(s)
            if s.reason and refusal is not None:
                reason += f"; this walk: {refusal}"
            if len(reason) > REASON_MAX:  # the column's limit; the whole reason is in /health
                reason = reason[: REASON_MAX - 3] + "..."
            self._put(result_for(ep, "unmeasurable", reason))

    def _calibrate(self, outlines: Outlines, size: tuple[int, int], s: CameraState) -> Any:
        c = s.config
        focal = focal_length(size, self.height_m, c.focal_px, c.hfov_deg)
        return calibrate_outlines(outlines, size, self.height_m, focal_px=focal, name=c.name)

    def _pooled(self, s: CameraState, size: tuple[int, int]) -> None:
        """Calibrate from the pool; use it when enough walks agree tightly enough."""
        k = len(s.pool)
        if k < self.min_episodes or (s.source == "walker" and s.result is None
                                     and k <= s.episodes_used):  # fmt: skip
            return  # too few yet, or fewer than the stored calibration was made from
        res = self._calibrate(pool_outlines(s.pool), size, s)
        if res.refusal is not None or res.camera is None:
            s.reason = f"the {k} walks pooled do not calibrate it: {res.refusal}"
            logger.warning("camera %s: %s", s.config.name, s.reason)
            return
        loose = res.sigma["height_m"] > MAX_SIGMA_HEIGHT_M
        loose = loose or max(res.sigma["pitch_deg"], res.sigma["roll_deg"]) > MAX_SIGMA_ANGLE_DEG
        if loose:
            s.reason = (
                f"the {k} walks pooled calibrate it too loosely to measure gait "
                f"(+-{100 * res.sigma['height_m']:.1f} cm, +-{res.sigma['pitch_deg']:.1f} "
                f"degrees; wanted within {100 * MAX_SIGMA_HEIGHT_M:.0f} cm and "
                f"{MAX_SIGMA_ANGLE_DEG:g} degrees): more walks across the view will tighten it"
            )
            logger.warning("camera %s: %s", s.config.name, s.reason)
            if k >= self.max_episodes:
                s.pool.pop(0)  # keep the latest walks: the room may have changed
            return
        self._adopt(s, res, k)

    def _cut(self, ep: Episode, s: CameraState) -> str | None:
        """Calibrate from a walk whose feet the image cuts (the body model, in a process of its
        own); None when it did, else why not (also the state's reason, and logged)."""
        c = s.config
        args = (ep, self.height_m, c.focal_px, c.hfov_deg, c.name, CUT_TRACK_FRAMES)
        started = time.monotonic()
        res: WalkerCalibration = self._in_process(cut_walk_calibration, args)
        took = time.monotonic() - started
        if res.refusal is not None or res.camera is None:
            # the daemon's way to give a calibration is the config, not analyze's --calib
            why = str(res.refusal).replace("give --calib", "name it in [[cameras]] calibration")
            refusal = f"feet cut (body model): {why}"
            s.reason = f"episode {ep.id}: {refusal}"
            logger.info(
                "camera %s: walk of episode %d does not calibrate it (body model, %.0f s): %s",
                c.name, ep.id, took, res.refusal,
            )  # fmt: skip
            return refusal
        s.cuts.append(res)
        if len(s.cuts) > self.max_episodes:
            s.cuts.pop(0)  # keep the latest walks: the room may have changed
        logger.info(
            "camera %s: walk of episode %d, its feet cut, calibrates it alone (body model, "
            "%.0f s): %s", c.name, ep.id, took, _describe(res),
        )  # fmt: skip
        self._combined(s)
        return None

    def _combined(self, s: CameraState) -> None:
        """Combine the feet-cut walks' cameras; use it when enough walks make it tight enough."""
        k = len(s.cuts)
        if k < self.min_episodes or (s.source == "walker" and s.result is None
                                     and k <= s.episodes_used):  # fmt: skip
            return  # too few yet, or fewer than the stored calibration was made from
        res = walker_cut.combine_walks(s.cuts)
        loose = res.sigma["height_m"] > MAX_SIGMA_HEIGHT_M
        loose = loose or max(res.sigma["pitch_deg"], res.sigma["roll_deg"]) > MAX_SIGMA_ANGLE_DEG
        if loose:
            heights = " / ".join(f"{w.height_m:.2f}" for w in s.cuts)
            s.reason = (
                f"the {k} walks with the feet cut calibrate it too loosely to measure gait "
                f"(camera {heights} m, combined +-{100 * res.sigma['height_m']:.1f} cm, "
                f"+-{res.sigma['pitch_deg']:.1f} degrees; wanted within "
                f"{100 * MAX_SIGMA_HEIGHT_M:.0f} cm and {MAX_SIGMA_ANGLE_DEG:g} degrees): aim "
                "the camera so the feet are in view, or calibrate it (gaitwatch calibrate board)"
            )
            logger.warning("camera %s: %s", s.config.name, s.reason)
            return
        self._adopt(s, res, k)

    def _adopt(self, s: CameraState, res: WalkerCalibration, k: int) -> None:
        """Store and use ``res`` (from ``k`` walks), unless the camera's calibration by the
        other method (feet visible / feet cut) has the tighter camera height."""
        cur = s.result
        if cur is not None and cur.method != res.method:
            if cur.sigma["height_m"] <= res.sigma["height_m"]:
                logger.info(
                    "camera %s: the calibration by %s (+-%.1f cm) is kept over the one by %s "
                    "from %d walk(s) (+-%.1f cm)", s.config.name, cur.method,
                    100 * cur.sigma["height_m"], res.method, k, 100 * res.sigma["height_m"],
                )  # fmt: skip
                return
        first = not s.calibrated
        path = state_file(self.config.storage.database, s.config.name)
        self._save(path, res, k)
        s.camera, s.result, s.source, s.file, s.episodes_used = res.camera, res, "walker", path, k
        s.reason = None
        self._use()
        logger.info(
            "camera %s %s from %d walk(s) (%s): %s; stored in %s", s.config.name,
            "calibrated" if first else "calibration refined", k, _method(res), _describe(res),
            path,
        )  # fmt: skip

    def _in_process(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
        """``fn(*args)`` in a spawned process (`_child_main`); Interrupted when the daemon
        stops meanwhile (the process is ended), RuntimeError when it dies, fails or takes
        longer than ``[workers] episode_timeout_s``."""
        ctx = mp.get_context("spawn")
        recv, send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child_main, args=(send, fn, args),
                           name="walker-calibration", daemon=True)  # fmt: skip
        proc.start()
        send.close()  # the child's end: EOF here once it is gone
        deadline = time.monotonic() + self.timeout_s
        try:
            while not recv.poll(0.5):
                if self._stop.is_set():
                    raise Interrupted("the daemon stopped before the walk was calibrated from")
                if not proc.is_alive():
                    raise RuntimeError(f"the calibration process ended (exit code {proc.exitcode})")
                if time.monotonic() > deadline:
                    raise RuntimeError(
                        f"the walk's calibration took longer than {self.timeout_s:g} s "
                        "([workers] episode_timeout_s)"
                    )
            try:
                status, value = recv.recv()
            except EOFError:
                raise RuntimeError(
                    f"the calibration process ended (exit code {proc.exitcode})"
                ) from None
        finally:
            recv.close()
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5.0)
        if status != "ok":
            raise RuntimeError(f"the calibration process failed: {value}")
        return value

    def _use(self) -> None:
        assert self._set_cameras is not None
        self._set_cameras(self.cameras)

    def _save(self, path: Path, res: WalkerCalibration, k: int) -> None:
        from gaitwatch.daemon.calibrate import calibfile

        assert res.camera is not None
        from gaitwatch.daemon.calibrate.walker import result_metadata

        meta = result_metadata(res, self.height_m, CALIBRATED_BY)
        meta["episodes_used"] = k
        comments = [
            f"calibrated from {k} walk(s) of the person ({self.height_m:.2f} m) by the gaitwatch "
            "daemon; a calibration file named in the config replaces it",
            _describe(res),
        ]
        calibfile.save(path, [res.camera], comments=comments, meta=meta)  # temp file + rename


def cut_walk_calibration(
    ep: Episode,
    height_m: float,
    focal_px: float | None,
    hfov_deg: float | None,
    name: str,
    track_frames: int,
) -> WalkerCalibration:
    """`walker_cut.calibrate_cut_walker` on an episode's first camera (run in the calibration
    process: its silhouettes unpacked one at a time, in memory)."""
    return walker_cut.calibrate_cut_walker(
        lambda: (ep.unpack(i)[0] for i in range(ep.frames)), ep.sizes[0], height_m,
        fps=ep.fps, focal_px=focal_px, hfov_deg=hfov_deg, name=name, track_frames=track_frames,
    )  # fmt: skip


def _child_main(conn: Any, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    """The calibration process: ``fn(*args)`` sent back as ("ok", value) or ("error", why);
    it exits at once should the daemon's process be gone."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the daemon decides when it stops
    parent = mp.parent_process()
    if parent is not None:

        def _exit_with_parent(sentinel: int = parent.sentinel) -> None:
            from multiprocessing.connection import wait

            wait([sentinel])
            os._exit(1)

        threading.Thread(target=_exit_with_parent, name="parent-watch", daemon=True).start()
    try:
        conn.send(("ok", fn(*args)))
    except Exception as exc:  # reported to the daemon, which logs it with the walk
        conn.send(("error", f"{type(exc).__name__}: {exc}"[:400]))
    finally:
        conn.close()


def _method(res: WalkerCalibration) -> str:
    """How a walker calibration was made, in words (the log's)."""
    how = "the feet cut: body model" if res.method == "body model" else "head-foot lines"
    return f"{how}, focal length {res.focal_source or 'estimated'}"


def _describe(res: WalkerCalibration) -> str:
    from gaitwatch.daemon.calibrate.walker import describe

    return describe(res)


def _words(cam: Camera, meta: dict[str, Any]) -> str:
    tilt, roll = pose_angles(cam)
    sigma = meta.get("camera_height_sigma_m")
    plus = f" (+-{100 * float(sigma):.1f} cm)" if isinstance(sigma, (int, float)) else ""
    return (
        f"camera {cam.center[2]:.2f} m above the floor{plus}, tilted {tilt:.1f} degrees, "
        f"roll {roll:.1f} degrees"
    )


def _sigma(res: WalkerCalibration | None, meta: dict[str, Any]) -> dict[str, float | None]:
    """One standard deviation of the camera's height, tilt, roll and focal length."""
    if res is not None:
        s = res.sigma
        vals = (s["height_m"], s["pitch_deg"], s["roll_deg"], s["focal_px"])
    else:
        keys = ("camera_height_sigma_m", "tilt_sigma_deg", "roll_sigma_deg", "focal_sigma_px")
        vals = tuple(meta.get(k) for k in keys)  # type: ignore[assignment]
    names = ("height_m", "tilt_deg", "roll_deg", "focal_px")
    return {n: (round(float(v), 4) if isinstance(v, (int, float)) else None)
            for n, v in zip(names, vals, strict=True)}  # fmt: skip
