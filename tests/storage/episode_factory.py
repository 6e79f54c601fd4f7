"""Synthetic episodes with consistent steps and strides, for storage and API tests."""

from __future__ import annotations

from datetime import datetime, timedelta

import numpy as np

from gaitwatch.storage.schemas import EpisodeCreate


def make_episode(
    rng: np.random.Generator,
    start: datetime,
    *,
    speed_mps: float = 1.1,
    stride_cv_pct: float = 2.5,
    camera: str = "hallway",
    status: str = "measured",
    n_steps: int = 8,
) -> EpisodeCreate:
    """One walk at about ``speed_mps`` with ``n_steps`` steps (half as many strides)."""
    if status != "measured":
        return EpisodeCreate(
            camera=camera,
            start=start,
            end=start + timedelta(seconds=3),
            status=status,
            reason=f"synthetic {status}",
        )
    step_time = 0.55 + rng.normal(0.0, 0.01)
    step_len = speed_mps * step_time
    steps, t = [], 0.3
    for i in range(n_steps):
        steps.append(
            {
                "side": "L" if i % 2 == 0 else "R",
                "bout": 0,
                "heel_strike_s": t,
                "toe_off_s": t + 0.65 * 2 * step_time,
                "time_s": step_time,
                "length_m": step_len + rng.normal(0.0, 0.01),
                "width_m": 0.1 + rng.normal(0.0, 0.005),
            }
        )
        t += step_time
    strides = [
        {
            "side": steps[i]["side"],
            "start_s": steps[i]["heel_strike_s"],
            "end_s": steps[i + 2]["heel_strike_s"],
            "time_s": 2 * step_time,
            "length_m": 2 * step_len,
            "speed_mps": speed_mps,
            "stance_pct": 62.0,
            "swing_pct": 38.0,
            "double_support_pct": 24.0,
            "bout": 0,
            "knee_rom_deg": 55.0 + rng.normal(0.0, 1.0),
            "hip_rom_deg": 38.0 + rng.normal(0.0, 1.0),
        }
        for i in range(n_steps - 2)
    ]
    duration = t + 0.3
    gait = {
        "speed_mps": speed_mps,
        "cadence_spm": 60.0 / step_time,
        "step_length_m": step_len,
        "step_length_l_m": step_len,
        "step_length_r_m": step_len,
        "stride_length_m": 2 * step_len,
        "step_width_m": 0.1,
        "stride_time_s": 2 * step_time,
        "stride_time_cv_pct": stride_cv_pct,
        "stance_pct": 62.0,
        "swing_pct": 38.0,
        "double_support_pct": 24.0,
        "knee_rom_l_deg": 55.0,
        "knee_rom_r_deg": 56.0,
        "hip_rom_l_deg": 38.0,
        "hip_rom_r_deg": 39.0,
        "step_asymmetry_pct": 3.0,
        "steps": n_steps,
        "strides": len(strides),
        "duration_s": duration,
        "distance_m": speed_mps * duration,
    }
    return EpisodeCreate(
        camera=camera,
        start=start,
        end=start + timedelta(seconds=duration),
        status="measured",
        quality=0.8,
        gait=gait,
        steps=steps,
        strides=strides,
    )
