"""deploy/: the systemd unit (checked by systemd-analyze when present), the example config."""

from __future__ import annotations

import configparser
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from gaitwatch.daemon.config import parse_config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEPLOY = REPO_ROOT / "deploy"


def _unit() -> configparser.ConfigParser:
    parser = configparser.ConfigParser(strict=False, interpolation=None)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    parser.read(DEPLOY / "gaitwatch.service")
    return parser


def test_unit_has_the_required_sandbox_and_lifecycle() -> None:
    svc = _unit()["Service"]
    expected = {
        "Type": "notify",
        "DynamicUser": "yes",
        "StateDirectory": "gaitwatch",
        "ProtectSystem": "strict",
        "ProtectHome": "yes",
        "PrivateTmp": "yes",
        "NoNewPrivileges": "yes",
        "IPAddressAllow": "localhost",
        "IPAddressDeny": "any",
        "SupplementaryGroups": "video",
        "Restart": "on-failure",
    }
    for key, value in expected.items():
        assert svc.get(key) == value, key
    assert int(svc["WatchdogSec"]) > 0
    assert svc["ExecStartPre"].endswith("gaitwatch run --validate-config")
    assert svc["ExecStart"].endswith("gaitwatch run")
    # duplicate Environment= lines: configparser keeps the last, so read the text
    text = (DEPLOY / "gaitwatch.service").read_text()
    assert "Environment=GAITWATCH_CONFIG=/etc/gaitwatch/config.toml" in text


def test_systemd_analyze_verify(tmp_path: Path) -> None:
    exe = shutil.which("systemd-analyze")
    if exe is None:
        pytest.skip("systemd-analyze is not installed here")
    gaitwatch = Path(sys.executable).with_name("gaitwatch")
    if not gaitwatch.exists():
        pytest.skip("the gaitwatch console script is not installed in this environment")
    # the unit names the installed path (/opt/gaitwatch/venv); point it at this venv's script
    text = (DEPLOY / "gaitwatch.service").read_text()
    unit = tmp_path / "gaitwatch.service"
    unit.write_text(text.replace("/opt/gaitwatch/venv/bin/gaitwatch", str(gaitwatch)))
    res = subprocess.run([exe, "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "gaitwatch.service" not in res.stderr, res.stderr  # no warning about our unit


def test_example_config_is_valid_and_covers_every_section() -> None:
    doc = tomllib.loads((DEPLOY / "config.example.toml").read_text())
    cfg = parse_config(doc)
    assert cfg.api.host == "127.0.0.1" and cfg.reports.nightly_at == "02:00"
    assert set(doc) == set(type(cfg).model_fields)


def test_install_script_is_valid_bash() -> None:
    script = DEPLOY / "install.sh"
    assert script.stat().st_mode & 0o111
    res = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_the_unit_is_sandboxed_to_an_exposure_of_2_or_better() -> None:
    """systemd's own exposure score of the unit (0 safest, 10 unsafe): at most 2.0."""
    exe = shutil.which("systemd-analyze")
    if exe is None:
        pytest.skip("systemd-analyze is not installed here")
    res = subprocess.run(
        [exe, "security", "--offline=true", str(DEPLOY / "gaitwatch.service")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    found = re.search(r"Overall exposure level for gaitwatch\.service: ([0-9.]+)", res.stdout)
    assert found is not None, res.stdout + res.stderr
    assert float(found.group(1)) <= 2.0, res.stdout
