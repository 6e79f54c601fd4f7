"""The daemon's TOML configuration: pydantic models validated once at start-up.

Every model forbids unknown keys, so a typo fails at start-up with a message
that names the key path (``cameras[0].sorce: unknown key``). Relative paths
are taken relative to the config file. The file is ``--config FILE``, else
``$GAITWATCH_CONFIG``, else ``/etc/gaitwatch/config.toml``.
"""

from __future__ import annotations

import ipaddress
import os
import re
import tomllib
from dataclasses import dataclass
from datetime import time
from pathlib import Path
from typing import Any, Literal
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from gaitwatch.tracker.camera import CalibrationError, Camera, parse_calibration
from gaitwatch.tracker.silhouette import SegmentationParams

CONFIG_ENV = "GAITWATCH_CONFIG"
DEFAULT_CONFIG_PATH = Path("/etc/gaitwatch/config.toml")


def _state_dir() -> Path:
    """systemd's StateDirectory when run as a service, else the user's state folder."""
    env = os.environ.get("STATE_DIRECTORY")
    if env:
        return Path(env.split(":")[0])
    return Path(os.environ.get("XDG_STATE_HOME", Path.home() / ".local" / "state")) / "gaitwatch"


class ConfigError(ValueError):
    """The configuration is invalid; ``messages`` holds one line per mistake."""

    def __init__(self, messages: list[str]) -> None:
        super().__init__("\n".join(messages))
        self.messages = messages


class BaseConfig(BaseModel):
    """Unknown keys are errors, so typos fail at start-up."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class PersonConfig(BaseConfig):
    height_m: float = Field(
        default=1.70,
        ge=0.5,
        le=2.5,
        title="Height",
        description="the person's standing height in metres (shoes off, as a doctor measures "
        "it); required when a camera has no calibration "
        "(the daemon calibrates it from this person walking by)",
    )


class CameraConfig(BaseConfig):
    name: str = Field(..., min_length=1, description="human name of the camera ('hallway')")
    source: str | int = Field(
        default=0, description="device index or path, a video file, or an rtsp:// / http:// URL"
    )
    calibration: Path | None = Field(
        default=None,
        description="calibration TOML (spec section 2); none: the daemon calibrates the camera "
        "from the person walking by ([walker_calibration], [person] height_m)",
    )
    focal_px: float | None = Field(
        default=None, gt=0, le=100_000, description="no calibration: the focal length in pixels"
    )
    hfov_deg: float | None = Field(
        default=None,
        gt=1,
        lt=179,
        description="no calibration: the horizontal field of view (the camera's data sheet)",
    )
    calibration_table: str | None = Field(
        default=None, description="table of that file; default the first"
    )
    pace: bool = Field(default=True, description="files only: play at the file's frame rate")
    loop: bool = Field(
        default=False,
        description="files only: at the end, play the file again (soak tests, demos)",
    )
    fps: float | None = Field(
        default=None, gt=0, le=240, description="frame rate when the source does not report one"
    )

    @field_validator("source")
    @classmethod
    def _source_not_empty(cls, v: str | int) -> str | int:
        if isinstance(v, int) and v < 0:
            raise ValueError("a device index must be >= 0")
        if isinstance(v, str) and not v.strip():
            raise ValueError("must not be empty: give a device path, a file or a URL")
        return v

    @model_validator(mode="after")
    def _focal_for_walker_only(self) -> CameraConfig:
        if self.calibration is None and self.calibration_table is not None:
            raise ValueError(
                f"calibration_table = {self.calibration_table!r} names a table of a calibration "
                "file, and calibration is not set: give calibration = FILE, or remove "
                "calibration_table (the camera is then calibrated from the walker)"
            )
        given = [k for k in ("focal_px", "hfov_deg") if getattr(self, k) is not None]
        if len(given) == 2:
            raise ValueError("give focal_px or hfov_deg, not both (hfov_deg sets the focal length)")
        if given and self.calibration is not None:
            raise ValueError(
                f"{given[0]} is for a camera calibrated from the walker, and this one names "
                f"calibration = {str(self.calibration)!r}, whose matrix gives the focal length: "
                f"remove {given[0]}"
            )
        return self

    @model_validator(mode="after")
    def _loop_files_only(self) -> CameraConfig:
        if self.loop and not _is_file(self.source):
            kind = "a URL" if _is_stream(self.source) else "a device"
            raise ValueError(
                f"loop = true is for video files only, and source {self.source!r} is {kind}; "
                "remove loop (a live camera never ends)"
            )
        return self


class StorageConfig(BaseConfig):
    database: Path = Field(
        default_factory=lambda: _state_dir() / "gaitwatch.db", description="SQLite file"
    )
    retention_days: int = Field(
        default=730,
        ge=35,  # the nightly report's baseline and trends need 5 weeks of episodes
        le=36500,
        description="episodes older than this are deleted each night",
    )


class ApiConfig(BaseConfig):
    allow_remote: bool = Field(default=False, description="allow a non-loopback bind address")
    host: str = Field(default="127.0.0.1", description="bind address; loopback unless allow_remote")
    port: int = Field(default=8765, ge=0, le=65535, description="TCP port; 0 picks a free one")
    token_file: Path = Field(
        default_factory=lambda: _state_dir() / "api-token",
        description="bearer token, created on first start with mode 0600",
    )
    enabled: bool = Field(default=True, description="serve the REST API")

    @field_validator("host")
    @classmethod
    def _loopback_only(cls, host: str, info: ValidationInfo) -> str:
        if info.data.get("allow_remote") or host == "localhost":
            return host
        try:
            loop = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loop = False
        if not loop:
            raise ValueError(
                f"{host!r} is not a loopback address; gait data stays on this machine "
                "unless you also set allow_remote = true"
            )
        return host


_HHMM = re.compile(r"^([01]\d|2[0-3]):([0-5]\d)$")


class ReportsConfig(BaseConfig):
    nightly_at: str = Field(default="02:00", description="local time HH:MM of the nightly report")
    timezone: str | None = Field(
        default=None, description="IANA zone ('Europe/Paris'); default: system"
    )

    @field_validator("nightly_at")
    @classmethod
    def _hhmm(cls, v: str) -> str:
        if not _HHMM.match(v):
            raise ValueError(f"expected HH:MM (24 h), got {v!r}")
        return v

    @field_validator("timezone")
    @classmethod
    def _zone(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            ZoneInfo(v)
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(
                f"unknown time zone {v!r}; use an IANA name like 'Europe/Paris'"
            ) from None
        return v

    @property
    def at(self) -> time:
        h, m = self.nightly_at.split(":")
        return time(int(h), int(m))


# The unit's TimeoutStopSec (deploy/gaitwatch.service): systemd kills gaitwatch after it.
UNIT_TIMEOUT_STOP_S = 60.0
# What stop() needs beside the workers' grace: capture and pipeline threads, the writer's
# last transaction and the API's shutdown.
STOP_MARGIN_S = 20.0


class TrackerOverrides(BaseConfig):
    """``[workers.tracker]``: typed overrides of the tracker's defaults (names of
    `gaitwatch.daemon.workers.TRACKER_KEYS` and ``IPF_KEYS``); every key optional.

    Strict types: ``M = "abc"`` or ``builds = "x"`` fail here, with the key named, instead of
    in every episode's worker. Bounds are the range in which the tracker still works.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    target_px: float | None = Field(default=None, gt=8, le=2000, description="person height, px")
    min_person_px: int | None = Field(default=None, ge=1, description="smallest silhouette, px")
    init_refine_iterations: int | None = Field(default=None, ge=0, le=1000)
    init_noise_scale: float | None = Field(default=None, gt=0, le=100)
    refine_M: int | None = Field(default=None, ge=0, le=100_000)
    leg_search: bool | None = None
    ankle_search: bool | None = None
    legs_swap: bool | None = None
    walk_backward: bool | None = None
    builds: list[float] | None = Field(
        default=None, min_length=1, max_length=64, description="girth factors tried"
    )
    floor_level: bool | None = None
    retrack_frames: int | None = Field(default=None, ge=0, le=10_000)
    M: int | None = Field(default=None, ge=1, le=100_000, description="particles kept")
    interval_deg: float | None = Field(default=None, ge=0, le=180)
    grid_points: int | None = Field(default=None, ge=1, le=15)
    noise_per: Literal["group", "particle"] | None = None
    grounded: bool | None = None

    @field_validator("builds")
    @classmethod
    def _positive_builds(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not all(0.3 <= b <= 3.0 for b in v):
            raise ValueError("each build is a girth factor between 0.3 and 3.0 (1.0 = average)")
        return v

    def overrides(self) -> dict[str, Any]:
        """The keys set, as `gaitwatch.daemon.workers.tracker_config` takes them."""
        out = self.model_dump(exclude_none=True)
        if "builds" in out:
            out["builds"] = tuple(out["builds"])
        return out


class WorkersConfig(BaseConfig):
    count: int = Field(default=1, ge=1, le=32, description="tracker worker processes")
    queue_size: int = Field(
        default=4,
        ge=1,
        le=256,
        description="episodes waiting for a worker; more are recorded skipped",
    )
    episode_timeout_s: float = Field(
        default=900.0, gt=0, description="a worker busy longer on one episode is killed (hung)"
    )
    stop_timeout_s: float = Field(
        default=20.0,
        ge=0,
        le=UNIT_TIMEOUT_STOP_S - STOP_MARGIN_S,
        description="on SIGTERM, how long in-flight episodes may still finish; at most "
        "the unit's TimeoutStopSec=60 less 20 s for writing and closing",
    )
    tracker: dict[str, Any] = Field(
        default_factory=dict,
        description="TrackerConfig overrides (M, interval_deg, builds...), typed, see "
        "TrackerOverrides",
    )

    @field_validator("tracker", mode="before")
    @classmethod
    def _typed_tracker(cls, v: Any) -> dict[str, Any]:
        if isinstance(v, TrackerOverrides):
            return v.overrides()
        return TrackerOverrides.model_validate(v).overrides()


class SegmentationConfig(BaseConfig):
    work_width: int = Field(default=320, ge=32, le=4096, description="segmentation width in pixels")
    var_threshold: float = Field(default=24.0, gt=0, description="MOG2 foreground threshold")
    learning_rate: float = Field(
        default=0.002, ge=0, le=1, description="background adaptation per frame"
    )
    warmup_frames: int = Field(default=30, ge=0, description="frames of fast learning at start-up")
    min_area_frac: float = Field(
        default=0.004, gt=0, lt=1, description="smallest person blob / frame"
    )
    max_area_frac: float = Field(default=0.6, gt=0, le=1, description="largest person blob / frame")
    freeze_max_frames: int = Field(default=3000, ge=1, description="longest freeze of a still blob")

    def params(self) -> SegmentationParams:
        try:
            return SegmentationParams(**self.model_dump())
        except ValueError as exc:  # cross-field checks live in SegmentationParams
            raise ConfigError([f"segmentation: {exc}"]) from None


class EpisodeConfig(BaseConfig):
    min_speed_mps: float = Field(
        default=0.25, gt=0, le=5, description="start: floor speed above this"
    )
    min_distance_m: float = Field(default=0.8, gt=0, le=50, description="start: moved this far")
    start_window_s: float = Field(default=1.5, gt=0, le=30, description="start: within this time")
    stop_speed_mps: float = Field(default=0.1, ge=0, le=5, description="stop: slower than this ...")
    stop_after_s: float = Field(default=1.5, gt=0, le=60, description="... for this long")
    lost_after_s: float = Field(
        default=0.5, gt=0, le=60, description="end: nobody seen for this long"
    )
    min_duration_s: float = Field(
        default=2.0, ge=0, le=600, description="shorter: recorded too_short"
    )
    max_duration_s: float = Field(default=30.0, gt=1, le=600, description="longer walks are split")
    pre_roll_s: float = Field(default=0.5, ge=0, le=10, description="frames kept before the start")
    max_memory_mb: int = Field(
        default=64,
        ge=1,
        le=65536,
        description="silhouettes of one episode (bit-packed); a longer one is split",
    )

    @model_validator(mode="after")
    def _order(self) -> EpisodeConfig:
        if self.stop_speed_mps >= self.min_speed_mps:
            raise ValueError("stop_speed_mps must be below min_speed_mps (hysteresis)")
        if self.min_duration_s >= self.max_duration_s:
            raise ValueError("min_duration_s must be below max_duration_s")
        return self


class WalkerCalibrationConfig(BaseConfig):
    """``[walker_calibration]``: how the daemon calibrates a camera that has no calibration file
    from the walks it sees (`gaitwatch.daemon.auto_calibration`)."""

    min_episodes: int = Field(
        default=2,
        ge=1,
        le=50,
        description="walks that calibrate before the camera is used to measure gait",
    )
    max_episodes: int = Field(
        default=10,
        ge=1,
        le=200,
        description="walks pooled at most; later walks no longer refine the calibration",
    )

    @model_validator(mode="after")
    def _order(self) -> WalkerCalibrationConfig:
        if self.max_episodes < self.min_episodes:
            raise ValueError(
                f"max_episodes ({self.max_episodes}) must be at least min_episodes "
                f"({self.min_episodes})"
            )
        return self


class LoggingConfig(BaseConfig):
    level: str = Field(default="INFO", description="DEBUG, INFO, WARNING or ERROR")

    @field_validator("level")
    @classmethod
    def _level(cls, v: str) -> str:
        v = v.upper()
        if v not in ("DEBUG", "INFO", "WARNING", "ERROR"):
            raise ValueError(f"expected DEBUG, INFO, WARNING or ERROR, got {v!r}")
        return v


class DaemonConfig(BaseConfig):
    """The whole file."""

    person: PersonConfig = Field(default_factory=PersonConfig)
    cameras: list[CameraConfig] = Field(..., min_length=1, max_length=8)
    storage: StorageConfig = Field(default_factory=lambda: StorageConfig())
    api: ApiConfig = Field(default_factory=lambda: ApiConfig())
    reports: ReportsConfig = Field(default_factory=lambda: ReportsConfig())
    workers: WorkersConfig = Field(default_factory=lambda: WorkersConfig())
    segmentation: SegmentationConfig = Field(default_factory=lambda: SegmentationConfig())
    episodes: EpisodeConfig = Field(default_factory=lambda: EpisodeConfig())
    walker_calibration: WalkerCalibrationConfig = Field(
        default_factory=lambda: WalkerCalibrationConfig()
    )
    logging: LoggingConfig = Field(default_factory=lambda: LoggingConfig())

    @field_validator("cameras")
    @classmethod
    def _unique_names(cls, v: list[CameraConfig]) -> list[CameraConfig]:
        names = [c.name for c in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"camera names must be unique; repeated: {', '.join(dup)}")
        return v


@dataclass(frozen=True)
class RuntimeConfig:
    """The validated config plus what is derived from it (calibrated cameras, zone).

    ``cameras[i]`` of a camera with no calibration file is a placeholder (`nominal_camera`)
    until the daemon has calibrated it from the walker (`gaitwatch.daemon.auto_calibration`).
    """

    config: DaemonConfig
    cameras: list[Camera]
    path: Path | None = None

    @property
    def tz(self) -> ZoneInfo | None:
        z = self.config.reports.timezone
        return ZoneInfo(z) if z else None


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _messages(exc: ValidationError) -> list[str]:
    msgs = []
    for err in exc.errors():
        # drop pydantic's union branch names ("str", "int") from the path
        loc = tuple(p for p in err["loc"] if p not in ("str", "int", "function-after"))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (check the spelling; see deploy/config.example.toml)"
        elif err["type"] == "missing":
            msg = "missing (required)"
        msg = msg.removeprefix("Value error, ")
        if loc and loc[-1] == "stop_timeout_s" and err["type"] == "less_than_equal":
            msg += (
                f" s: the unit's TimeoutStopSec={UNIT_TIMEOUT_STOP_S:g} kills gaitwatch before "
                f"it has written and closed ({STOP_MARGIN_S:g} s); raise TimeoutStopSec too"
            )
        msgs.append(f"{_loc(loc)}: {msg}")
    return list(dict.fromkeys(msgs))


def _resolve(base: Path, p: Path) -> Path:
    p = p.expanduser()
    # normpath, not resolve(): a symbolic link must stay visible to path_problems
    return p if p.is_absolute() else Path(os.path.normpath(base / p))


def parse_config(doc: dict[str, Any], base_dir: Path | None = None) -> DaemonConfig:
    """Validate a parsed TOML document; `ConfigError` lists every mistake."""
    try:
        cfg = DaemonConfig.model_validate(doc)
    except ValidationError as exc:
        raise ConfigError(_messages(exc)) from None
    walker = walker_problems(cfg)
    if walker:
        raise ConfigError(walker)
    if base_dir is None:
        return cfg
    cams = []
    for c in cfg.cameras:
        update: dict[str, Any] = {}
        if c.calibration is not None:
            update["calibration"] = _resolve(base_dir, c.calibration)
        if isinstance(c.source, str) and _is_relative_file(c.source):
            update["source"] = str(_resolve(base_dir, Path(c.source)))
        cams.append(c.model_copy(update=update))
    storage = cfg.storage.model_copy(update={"database": _resolve(base_dir, cfg.storage.database)})
    api = cfg.api.model_copy(update={"token_file": _resolve(base_dir, cfg.api.token_file)})
    return cfg.model_copy(update={"cameras": cams, "storage": storage, "api": api})


def walker_problems(cfg: DaemonConfig) -> list[str]:
    """What a camera with no calibration file needs: the person's height, stated (the walker
    is the calibration's yardstick; a default would be a made-up camera), and to be the lone
    camera (several need one world frame, which walks seen apart do not give)."""
    missing = [i for i, c in enumerate(cfg.cameras) if c.calibration is None]
    if not missing:
        return []
    out = []
    i = missing[0]
    name = cfg.cameras[i].name
    if "height_m" not in cfg.person.model_fields_set:
        out.append(
            f"person.height_m: missing; cameras[{i}] ({name}) has no calibration, so the daemon "
            "calibrates it from the person walking by and needs their height: add [person] "
            "height_m = 1.72 (their height in metres), or give "
            f"cameras[{i}].calibration (gaitwatch calibrate board / floor / walker)"
        )
    if len(cfg.cameras) > 1:
        out.extend(
            f"cameras[{k}].calibration: missing (required with several cameras): only a lone "
            "camera is calibrated from the walker; several cameras need one world frame, so "
            "calibrate each with gaitwatch calibrate board / floor"
            for k in missing
        )
    return out


def nominal_camera(c: CameraConfig, size: tuple[int, int] = (640, 480)) -> Camera:
    """A placeholder for a camera with no calibration file: its focal length (``focal_px``,
    ``hfov_deg``, else a 60-degree view) and no floor pose. Never used to measure."""
    w, h = size
    f = c.focal_px or 0.5 * w / np.tan(np.radians(c.hfov_deg or 60.0) / 2)
    K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(c.name, (w, h), K, np.zeros(4), np.zeros(3), np.zeros(3), "walker")


def _is_stream(source: str | int) -> bool:
    return isinstance(source, str) and "://" in source


def _is_file(source: str | int) -> bool:
    """Whether a source is a video file (not a device index, /dev path or URL)."""
    if isinstance(source, int) or source.isdigit() or source.startswith("/dev/"):
        return False
    return not _is_stream(source)


def _is_relative_file(source: str) -> bool:
    return not _is_stream(source) and not source.isdigit() and not Path(source).is_absolute()


def load_cameras(cfg: DaemonConfig) -> list[Camera]:
    """The calibrated camera of each ``[[cameras]]`` entry, in config order."""
    errors: list[str] = []
    cameras: list[Camera] = []
    for i, c in enumerate(cfg.cameras):
        key = f"cameras[{i}].calibration"
        if c.calibration is None:
            cameras.append(nominal_camera(c))
            continue
        try:
            doc = tomllib.loads(read_utf8(c.calibration))
            cams = parse_calibration(doc)
        except UnicodeDecodeError as exc:
            errors.append(f"{key}: {c.calibration} is not UTF-8 text ({_bad_byte(exc)})")
            continue
        except OSError as exc:
            errors.append(f"{key}: cannot read {c.calibration}: {exc.strerror or exc}")
            continue
        except tomllib.TOMLDecodeError as exc:
            errors.append(f"{key}: {c.calibration} is not valid TOML: {exc}")
            continue
        except CalibrationError as exc:
            errors.append(f"{key}: {c.calibration}: {exc}")
            continue
        if c.calibration_table is None:
            cameras.append(cams[0])
            continue
        match = [cam for cam in cams if cam.table == c.calibration_table]
        if not match:
            tables = ", ".join(cam.table for cam in cams)
            errors.append(
                f"cameras[{i}].calibration_table: no table {c.calibration_table!r} in "
                f"{c.calibration} (it has: {tables})"
            )
            continue
        cameras.append(match[0])
    if errors:
        raise ConfigError(errors)
    return cameras


def config_path(arg: str | os.PathLike[str] | None) -> Path:
    """``--config`` if given, else ``$GAITWATCH_CONFIG``, else the system default."""
    if arg:
        return Path(arg)
    env = os.environ.get(CONFIG_ENV)
    return Path(env) if env else DEFAULT_CONFIG_PATH


def load_config(path: str | os.PathLike[str] | None = None) -> RuntimeConfig:
    """Read, validate and derive the whole configuration; `ConfigError` on any mistake."""
    p = config_path(path)
    try:
        text = read_utf8(p)
    except UnicodeDecodeError as exc:
        raise ConfigError(
            [f"config file {p}: not UTF-8 text ({_bad_byte(exc)}); save it as UTF-8"]
        ) from None
    except OSError as exc:
        raise ConfigError(
            [
                f"config file {p}: cannot read it ({exc.strerror or exc}); pass --config FILE "
                f"or set {CONFIG_ENV}"
            ]
        ) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([f"config file {p}: not valid TOML: {exc}"]) from None
    cfg = parse_config(doc, base_dir=p.resolve().parent)
    return runtime(cfg, path=p)


def runtime(cfg: DaemonConfig, path: Path | None = None) -> RuntimeConfig:
    """Derive the runtime values and check what needs more than one key, or the disk."""
    problems = path_problems(cfg)
    if problems:
        raise ConfigError(problems)
    cameras = load_cameras(cfg)
    cfg.segmentation.params()
    return RuntimeConfig(config=cfg, cameras=cameras, path=path)


def read_utf8(path: Path) -> str:
    """The text of ``path``; UnicodeDecodeError when it is not UTF-8 (OSError as usual)."""
    if path.is_dir():
        raise IsADirectoryError(21, "it is a folder, not a file")
    return path.read_bytes().decode("utf-8")


def _bad_byte(exc: UnicodeDecodeError) -> str:
    return f"byte 0x{exc.object[exc.start]:02x} at offset {exc.start}"


def _existing_parent(p: Path) -> Path:
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _writable_place(key: str, p: Path) -> str | None:
    """Why a file gaitwatch writes at ``p`` cannot be there, or None."""
    if p.is_symlink():
        return (
            f"{key}: {p} is a symbolic link; gaitwatch writes its own file there and will "
            "not follow a link (its target would be read and chmod-ed); give a plain path"
        )
    if p.is_dir():
        return f"{key}: {p} is a folder; give the path of a file in it, e.g. {p / p.name}"
    if p.exists():
        if not p.is_file():
            return f"{key}: {p} is not a regular file"
        if not os.access(p, os.W_OK):
            return f"{key}: {p} is not writable by this user (read-only or immutable)"
    folder = _existing_parent(p.parent)
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{key}: cannot write in {folder} (read-only or not this user's); make it writable"
    return None


def path_problems(cfg: DaemonConfig) -> list[str]:
    """The files the daemon writes (database, token): folders, links, read-only places."""
    out = [_writable_place("storage.database", cfg.storage.database)]
    if cfg.api.enabled:
        token = _writable_place("api.token_file", cfg.api.token_file)
        if token and cfg.api.token_file.is_file() and not cfg.api.token_file.is_symlink():
            token = None  # an existing token is only read; it need not be writable
        out.append(token)
    return [m for m in out if m]
