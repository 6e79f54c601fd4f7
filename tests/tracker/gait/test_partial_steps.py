"""A bout's first or last step cut short by the view's edge does not stand for the walk."""

from __future__ import annotations

from gaitwatch.tracker.gait.analysis import _partial_end_steps


def _steps(*lengths: float | None, bout: int = 0) -> list[dict[str, object]]:
    return [{"bout": bout, "length_m": v} for v in lengths]


def test_a_short_last_step_is_partial_and_a_short_middle_step_is_not() -> None:
    # the rendered walk's analysis with a walker calibration: 0.68, 0.70, 0.67, then 0.22 m
    assert _partial_end_steps(_steps(0.68, 0.70, 0.67, 0.22)) == [3]
    assert _partial_end_steps(_steps(0.25, 0.70, 0.67, 0.69)) == [0]
    assert _partial_end_steps(_steps(0.68, 0.22, 0.67, 0.70)) == []  # the walk's own (a stumble)
    assert _partial_end_steps(_steps(0.68, 0.22)) == []  # too few to tell
    assert _partial_end_steps(_steps(0.68, None, 0.66, 0.2)) == [3]
    two = _steps(0.7, 0.7, 0.1) + _steps(0.6, 0.6, 0.6, bout=1)
    assert _partial_end_steps(two) == [2]
