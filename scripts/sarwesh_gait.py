#!/usr/bin/env python3
"""Gait extraction on a tracked sarwesh clip against the manual annotation (a dev check, issue 16).

Reads an ``analyze`` JSON of sarwesh.mp4 and tests/data/sarwesh_annotation.toml,
runs `analyze_gait` and prints each annotated heel strike beside the nearest one
found (frame, foot), the steps and the cadence against the manual count. The
tracker output is not stored in the repo (no golden file): make it with
``gaitwatch analyze ... --json /tmp/sarwesh.json`` first.

Usage::

    .venv/bin/python scripts/sarwesh_gait.py /tmp/sarwesh.json
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from gaitwatch.synth.mocap import load_trial
from gaitwatch.tracker.gait import analyze_gait

ANNOTATION = Path(__file__).resolve().parents[1] / "tests" / "data" / "sarwesh_annotation.toml"


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        raise SystemExit("usage: sarwesh_gait.py ANALYZE_JSON")
    ann = tomllib.loads(ANNOTATION.read_text())
    trial = load_trial(Path(argv[0]))
    first = json.loads(Path(argv[0]).read_text())["frames"][0]["index"]
    r = analyze_gait(trial.points, trial.fps, weights=trial.weights)
    hs = [(e["frame"] + first, e["foot"]) for e in r.events if e["type"] == "heel_strike"]
    found = np.array([f for f, _ in hs]) if hs else np.zeros(0)
    matched = 0
    for frame, foot in ann["heel_strikes"]:
        if found.size:
            k = int(np.argmin(np.abs(found - frame)))
            ok = abs(found[k] - frame) <= ann["frame_tolerance"] + 1.0
            matched += ok
            mark = "ok" if ok else "MISS"
            print(f"manual {foot:5s} {frame:6.1f}  found {hs[k][1]:5s} {hs[k][0]:6.1f}  {mark}")
        else:
            print(f"manual {foot:5s} {frame:6.1f}  found nothing")
    feet = [f for _, f in hs]
    alternating = all(a != b for a, b in zip(feet, feet[1:], strict=False))
    p = r.parameters
    cad = p["cadence_spm"]
    print(json.dumps({
        "heel_strikes_found": [[round(f, 2), ft] for f, ft in hs],
        "manual_heel_strikes_matched": f"{matched}/{len(ann['heel_strikes'])}",
        "alternating": alternating, "steps": p["steps"], "manual_steps": ann["steps"],
        "cadence_spm": cad, "manual_cadence_spm": ann["cadence_spm"],
        "cadence_error_spm": None if cad is None else round(cad - ann["cadence_spm"], 2),
        "speed_mps": p["speed_mps"], "step_length_m": p["step_length_m"],
        "verdict": r.verdict, "null_reasons": r.null_reasons, "notes": r.notes,
    }))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
