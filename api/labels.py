"""How each reported gait parameter is named and printed: label, unit, digits, direction.

Shared by the text report (`gaitwatch report`), the HTML report and the dashboard's trend
data, so that a parameter reads the same everywhere.
"""

from __future__ import annotations

from typing import Literal, NamedTuple


class Label(NamedTuple):
    label: str
    unit: str
    digits: int
    #: which way is healthier, or None where neither direction is (step width, quality)
    better: Literal["higher", "lower"] | None = None


#: The parameters of the nightly report, in the order they are printed.
LABELS: dict[str, Label] = {
    "speed_mps": Label("walking speed", "m/s", 2, "higher"),
    "cadence_spm": Label("cadence", "steps/min", 0, "higher"),
    "step_length_m": Label("step length", "m", 2, "higher"),
    "stride_length_m": Label("stride length", "m", 2, "higher"),
    "step_width_m": Label("step width", "m", 2),
    "stride_time_s": Label("stride time", "s", 2),
    "stride_time_cv_pct": Label("stride-time variability", "%", 1, "lower"),
    "double_support_pct": Label("double support", "% of cycle", 0, "lower"),
    "step_asymmetry_pct": Label("step asymmetry", "%", 0, "lower"),
    "quality": Label("tracking quality", "0..1", 2),
}

#: The parameters drawn as trend plots on the dashboard and in the printable report.
TREND_KEYS: tuple[str, ...] = (
    "speed_mps",
    "cadence_spm",
    "step_length_m",
    "stride_time_cv_pct",
    "double_support_pct",
)
