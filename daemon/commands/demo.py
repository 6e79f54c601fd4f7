"""`gaitwatch demo`: the whole daemon path on a built-in scene, with no set-up.

It renders a person walking into an empty room (the project's own scene
renderer), writes it as a video file in a temporary folder, and runs the real
daemon on it: capture -> segmentation -> episode detection -> a worker process
(IPF tracking + gait) -> a temporary SQLite database -> the REST API on a free
loopback port. It prints the episode's gait parameters beside the scene's
truth, the balance summary, and where the API and its token are.

The truth has two columns. "scene 3D" is the same gait computation on the
scene's own 3D points: what the tracker would give were it exact. "design"
is what the walk was generated with; its events are the generator's, not
Zeni's coordinate events, so its stance and double support are not what
any kinematic method reads off these feet (on the demo walk the scene's own
points read double support 28 % against the design's 21 %).
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

HELP = "run the whole pipeline on a built-in walking scene and print the gait it measures"

logger = logging.getLogger(__name__)

SHOWN = (
    ("speed_mps", "walking speed", "m/s"),
    ("cadence_spm", "cadence", "steps/min"),
    ("step_length_m", "step length", "m"),
    ("stride_length_m", "stride length", "m"),
    ("step_width_m", "step width", "m"),
    ("stride_time_s", "stride time", "s"),
    ("stride_time_cv_pct", "stride-time variability", "%"),
    ("stance_pct", "stance", "% of cycle"),
    ("double_support_pct", "double support", "% of cycle"),
    ("knee_rom_l_deg", "knee range of motion L", "deg"),
    ("knee_rom_r_deg", "knee range of motion R", "deg"),
    ("step_asymmetry_pct", "step asymmetry", "%"),
    ("steps", "steps", ""),
    ("duration_s", "duration", "s"),
    ("quality", "quality", "0..1"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seconds", type=float, default=7.0, help="length of the scene (default 7 s)"
    )
    parser.add_argument(
        "--serve",
        action="store_true",
        help="keep the daemon and its API running after the result (Ctrl-C to stop)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="track with 27 selected particles instead of the paper's 81 (about 3x faster)",
    )
    parser.add_argument(
        "--keep", action="store_true", help="keep the temporary folder (scene and database)"
    )


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def _config_text(scene: Any, state: Path, quick: bool) -> str:
    tracker = "[workers.tracker]\nM = 27\n" if quick else ""
    return f"""# written by `gaitwatch demo`
[person]
height_m = 1.72

[[cameras]]
name = "demo"
source = "{scene.videos[0]}"
calibration = "{scene.calibration}"
pace = false

[storage]
database = "{state / "gaitwatch.db"}"

[api]
host = "127.0.0.1"
port = 0
token_file = "{state / "api-token"}"

[workers]
count = 1
{tracker}"""


def scene_parameters(truth: dict[str, Any]) -> dict[str, Any]:
    """The gait parameters of the scene's own 3D points (the ground-truth JSON's frames)."""
    from gaitwatch.tracker.gait import analyze_gait

    frames = truth.get("frames") or []
    if not frames:
        return {}
    n = 1 + max(f["index"] for f in frames)
    points = {name: np.full((n, 3), np.nan) for name in truth["joints"]}
    for f in frames:
        for name, p in f["points"].items():
            points[name][f["index"]] = p
    return dict(analyze_gait(points, float(truth["fps"])).parameters)


def _print_results(daemon: Any, truth: dict[str, Any], took: float) -> int:
    import httpx

    url = daemon.api.url
    headers = {"Authorization": f"Bearer {daemon.token}"}
    page = httpx.get(f"{url}/api/v1/episodes", headers=headers, timeout=10).json()
    items = page.get("items", [])
    print(f"\ngaitwatch demo: {len(items)} episode(s) found in {took:.0f} s")
    measured = [e for e in items if e["status"] == "measured"]
    for e in items:
        if e["status"] != "measured":
            print(f"  episode {e['id']}: {e['status']} ({e.get('reason')})")
    design = truth.get("params", {})
    scene = scene_parameters(truth)
    for e in measured:
        print(f"\nepisode {e['id']} ({e['start']} .. {e['end']}), camera {e['camera']}")
        print(f"  {'parameter':<26}{'measured':>10}{'scene 3D':>10}{'design':>10}  unit")
        for key, label, unit in SHOWN:
            row = [_fmt(v.get(key)) for v in (e["gait"], scene, design)]
            print(f"  {label:<26}{row[0]:>10}{row[1]:>10}{row[2]:>10}  {unit}")
    balance = httpx.get(f"{url}/api/v1/balance", headers=headers, timeout=10)
    print("\nbalance summary:")
    if balance.status_code == 200:
        b = balance.json()
        print(f"  score {_fmt(b.get('score'))}, level {b.get('level')}, as of {b.get('as_of')}")
        for c in b.get("components", [])[:6]:
            if isinstance(c, dict):
                name = c.get("name") or c.get("key")
                print(f"  - {name}: {_fmt(c.get('value'))} ({c.get('status', c.get('level', ''))})")
    else:
        print(f"  not available ({balance.status_code}: {balance.text[:200]})")
    print(
        f"\nAPI: {url}  (dashboard at {url}/; OpenAPI at {url}/openapi.json with the token; "
        "/health needs none)"
    )
    print(f"token file: {daemon.config.api.token_file}")
    print(f'try: curl -H "Authorization: Bearer $(cat {daemon.config.api.token_file})" '
          f"{url}/api/v1/episodes")  # fmt: skip
    return 0 if measured else 1


def run(args: argparse.Namespace) -> int:
    from gaitwatch.daemon.app import Daemon
    from gaitwatch.daemon.config import load_config
    from gaitwatch.daemon.scene_files import demo_scene

    if not 3.0 <= args.seconds <= 60.0:
        print("gaitwatch demo: --seconds must be within 3..60", file=sys.stderr)
        return 2
    if not getattr(args, "verbose", False):
        logging.getLogger().setLevel(logging.WARNING)  # the printed result is the output
    root = Path(tempfile.mkdtemp(prefix="gaitwatch-demo-"))
    state = root / "state"
    daemon = None
    try:
        print(f"gaitwatch demo: rendering a {args.seconds:g} s walking scene in {root} ...")
        scene = demo_scene(root / "scene", seconds=args.seconds)
        truth = json.loads(scene.ground_truth.read_text())
        cfg = root / "config.toml"
        cfg.write_text(_config_text(scene, state, args.quick))
        daemon = Daemon(load_config(cfg))
        t0 = time.monotonic()
        daemon.start()
        print("gaitwatch demo: daemon running (capture -> episodes -> worker -> SQLite -> API)")
        if not daemon.wait_idle(timeout=600):
            print("gaitwatch demo: the pipeline did not finish within 10 minutes", file=sys.stderr)
            return 1
        rc = _print_results(daemon, truth, time.monotonic() - t0)
        if args.serve:
            stop = threading.Event()
            signal.signal(signal.SIGINT, lambda *_: stop.set())
            signal.signal(signal.SIGTERM, lambda *_: stop.set())
            print("\nserving; Ctrl-C to stop")
            stop.wait()
        return rc
    finally:
        if daemon is not None:
            daemon.stop()
        if args.keep or args.serve:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)
