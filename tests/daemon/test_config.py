"""The daemon configuration: defaults, one message per mistake naming the key, paths, env."""

from __future__ import annotations

from pathlib import Path

import pytest

from gaitwatch.daemon.cli import main
from gaitwatch.daemon.config import CONFIG_ENV, ConfigError, config_path, load_config, parse_config
from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker.camera import format_calibration

REPO_ROOT = Path(__file__).resolve().parents[2]
MINIMAL = {"cameras": [{"name": "hallway", "source": "/dev/video0", "calibration": "c.toml"}]}


def _errors(doc: dict) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_config(doc)
    return info.value.messages


def _write(tmp_path: Path, text: str) -> Path:
    cam = side_view((320, 240), name="hallway")
    (tmp_path / "calib.toml").write_text(format_calibration([cam]))
    p = tmp_path / "config.toml"
    p.write_text(text)
    return p


def test_minimal_config_has_working_defaults() -> None:
    cfg = parse_config(MINIMAL)
    assert cfg.person.height_m == 1.70
    assert cfg.api.host == "127.0.0.1" and cfg.api.port == 8765
    assert cfg.reports.nightly_at == "02:00" and cfg.workers.count == 1
    assert cfg.cameras[0].pace is True and cfg.cameras[0].calibration_table is None
    assert cfg.segmentation.params().work_width == 320


def test_each_mistake_gets_one_message_naming_its_key() -> None:
    doc = {
        "person": {"height_m": 3.0},
        "cameras": [{"name": "a", "sorce": "x", "calibration": "c.toml"}],
        "api": {"host": "0.0.0.0"},
        "reports": {"nightly_at": "2am"},
        "workers": {"count": 0},
    }
    msgs = _errors(doc)
    assert len(msgs) == 5
    joined = "\n".join(msgs)
    assert "person.height_m: " in joined
    assert "cameras[0].sorce: unknown key" in joined
    assert "api.host: '0.0.0.0' is not a loopback address" in joined
    assert "reports.nightly_at: expected HH:MM" in joined
    assert "workers.count: " in joined


def test_missing_and_duplicate_cameras() -> None:
    assert _errors({}) == ["cameras: missing (required)"]
    cam = MINIMAL["cameras"][0]
    msgs = _errors({"cameras": [cam, cam]})
    assert msgs == ["cameras: camera names must be unique; repeated: hallway"]


def test_remote_api_needs_explicit_consent_and_timezone_is_checked() -> None:
    cfg = parse_config({**MINIMAL, "api": {"host": "0.0.0.0", "allow_remote": True}})
    assert cfg.api.host == "0.0.0.0"
    assert _errors({**MINIMAL, "reports": {"timezone": "Mars/Olympus"}}) == [
        "reports.timezone: unknown time zone 'Mars/Olympus'; use an IANA name like 'Europe/Paris'"
    ]


def test_episode_thresholds_must_keep_hysteresis() -> None:
    msgs = _errors({**MINIMAL, "episodes": {"min_speed_mps": 0.2, "stop_speed_mps": 0.3}})
    assert msgs == ["episodes: stop_speed_mps must be below min_speed_mps (hysteresis)"]


def test_relative_paths_are_relative_to_the_config_file(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        '[[cameras]]\nname = "hallway"\nsource = "walk.mp4"\ncalibration = "calib.toml"\n'
        '[storage]\ndatabase = "state/g.db"\n',
    )
    rt = load_config(p)
    cam = rt.config.cameras[0]
    assert cam.source == str(tmp_path / "walk.mp4") and cam.calibration == tmp_path / "calib.toml"
    assert rt.config.storage.database == tmp_path / "state" / "g.db"
    assert rt.cameras[0].name == "hallway" and rt.cameras[0].size == (320, 240)


def test_calibration_problems_name_the_key(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        '[[cameras]]\nname = "a"\ncalibration = "calib.toml"\ncalibration_table = "cam_9"\n'
        '[[cameras]]\nname = "b"\ncalibration = "absent.toml"\n',
    )
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msgs = info.value.messages
    assert len(msgs) == 2
    assert msgs[0].startswith("cameras[0].calibration_table: no table 'cam_9'")
    assert msgs[1].startswith("cameras[1].calibration: cannot read")


def test_config_path_from_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path / "x.toml"))
    assert config_path(None) == tmp_path / "x.toml"
    assert config_path("other.toml") == Path("other.toml")


def test_validate_config_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _write(tmp_path, '[[cameras]]\nname = "a"\ncalibration = "calib.toml"\n')
    assert main(["run", "--config", str(good), "--validate-config"]) == 0
    assert "is valid" in capsys.readouterr().out
    monkeypatch.setenv(CONFIG_ENV, str(good))
    assert main(["run", "--validate-config"]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text('[[cameras]]\nname = "a"\ncalibration = "calib.toml"\n[api]\nprot = 1\n')
    assert main(["run", "--config", str(bad), "--validate-config"]) == 2
    assert "api.prot: unknown key" in capsys.readouterr().err
    broken = tmp_path / "broken.toml"
    broken.write_text("[[cameras]\n")
    assert main(["run", "--config", str(broken), "--validate-config"]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    tracker = tmp_path / "tracker.toml"
    tracker.write_text(
        '[[cameras]]\nname = "a"\ncalibration = "calib.toml"\n[workers.tracker]\nparticles = 5\n'
    )
    assert main(["run", "--config", str(tracker), "--validate-config"]) == 2
    assert "workers.tracker.particles: unknown key" in capsys.readouterr().err


def test_example_config_is_valid(tmp_path: Path) -> None:
    example = REPO_ROOT / "deploy" / "config.example.toml"
    if not example.exists():
        pytest.skip("deploy/config.example.toml not written yet")
    text = example.read_text()
    cfg = parse_config(__import__("tomllib").loads(text))
    assert cfg.cameras[0].name


def test_loop_is_for_video_files_only() -> None:
    def cam(source: object, **kw: object) -> dict:
        return {"cameras": [{"name": "a", "source": source, "calibration": "c.toml", **kw}]}

    assert parse_config(MINIMAL).cameras[0].loop is False
    assert parse_config(cam("walk.mp4", loop=True)).cameras[0].loop is True
    for source, kind in ((0, "a device"), ("/dev/video0", "a device"), ("rtsp://h/cam", "a URL")):
        (msg,) = _errors(cam(source, loop=True))
        assert msg.startswith("cameras[0]: loop = true is for video files only")
        assert kind in msg and "remove loop" in msg
    (msg,) = _errors(cam("walk.mp4", loop="sometimes"))
    assert msg.startswith("cameras[0].loop: ")


def _validate(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    cfg = _write(tmp_path, '[[cameras]]\nname = "a"\ncalibration = "calib.toml"\n' + text)
    assert main(["run", "--config", str(cfg), "--validate-config"]) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('M = "abc"', "workers.tracker.M: Input should be a valid integer"),
        ('builds = "x"', "workers.tracker.builds: Input should be a valid list"),
        ("builds = [1.0, 9.0]", "girth factor between 0.3 and 3.0"),
        ("grid_points = 0", "workers.tracker.grid_points: Input should be greater than"),
        ('noise_per = "each"', "workers.tracker.noise_per: Input should be 'group' or"),
        ('leg_search = "yes"', "workers.tracker.leg_search: Input should be a valid boolean"),
    ],
)
def test_tracker_table_is_typed_and_bounded(
    tmp_path: Path, table: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert message in _validate(tmp_path, f"[workers.tracker]\n{table}\n", capsys)


def test_tracker_overrides_reach_the_tracker_as_its_types() -> None:
    from gaitwatch.daemon.workers import tracker_config

    cfg = parse_config({**MINIMAL, "workers": {"tracker": {"M": 27, "builds": [1.0, 1.1]}}})
    assert cfg.workers.tracker == {"M": 27, "builds": (1.0, 1.1)}
    tc = tracker_config(cfg.workers.tracker)
    assert tc.ipf.M == 27 and tc.builds == (1.0, 1.1)


def test_stop_timeout_beyond_the_units_stop_timeout_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _validate(tmp_path, "[workers]\nstop_timeout_s = 100\n", capsys)
    assert "workers.stop_timeout_s" in err and "TimeoutStopSec=60" in err
    unit = (REPO_ROOT / "deploy" / "gaitwatch.service").read_text()
    from gaitwatch.daemon.config import STOP_MARGIN_S, UNIT_TIMEOUT_STOP_S

    assert f"TimeoutStopSec={UNIT_TIMEOUT_STOP_S:g}\n" in unit
    assert STOP_MARGIN_S > 0


def test_non_utf8_config_and_calibration_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = _write(tmp_path, "")
    cfg.write_bytes(b'[[cameras]]\nname = "caf\xe9"\ncalibration = "calib.toml"\n')
    assert main(["run", "--config", str(cfg), "--validate-config"]) == 2
    assert "not UTF-8 text (byte 0xe9 at offset 23)" in capsys.readouterr().err
    cfg.write_text('[[cameras]]\nname = "a"\ncalibration = "calib.toml"\n')
    (tmp_path / "calib.toml").write_bytes(b"# \xff\n")
    assert main(["run", "--config", str(cfg), "--validate-config"]) == 2
    err = capsys.readouterr().err
    assert "cameras[0].calibration:" in err and "is not UTF-8 text" in err


def test_database_and_token_paths_that_are_folders_or_links_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "dbdir").mkdir(mode=0o755)
    err = _validate(tmp_path, '[storage]\ndatabase = "dbdir"\n', capsys)
    assert "storage.database:" in err and "is a folder" in err
    assert (tmp_path / "dbdir").stat().st_mode & 0o777 == 0o755  # untouched
    secret = tmp_path / "secret.txt"
    secret.write_text("x" * 40)
    secret.chmod(0o644)
    (tmp_path / "token-link").symlink_to(secret)
    err = _validate(tmp_path, '[api]\ntoken_file = "token-link"\n', capsys)
    assert "api.token_file:" in err and "symbolic link" in err
    assert secret.stat().st_mode & 0o777 == 0o644  # the target is left alone
    (tmp_path / "tokdir").mkdir()
    err = _validate(tmp_path, '[api]\ntoken_file = "tokdir"\n', capsys)
    assert "api.token_file:" in err and "is a folder" in err
