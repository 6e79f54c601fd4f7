"""Gait-event rules on hand-made event lists: close heel strikes of opposite feet."""

from __future__ import annotations

import numpy as np

from gaitwatch.tracker.gait.bouts import Bout
from gaitwatch.tracker.gait.events import (
    HEEL_STRIKE,
    MIN_STEP_S,
    TOE_OFF,
    Event,
    drop_close_heel_strikes,
)

FPS = 20.0
F, L = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def _ev(t: float, foot: str, kind: str = HEEL_STRIKE, bout: int = 0) -> Event:
    return Event(t, t * FPS, foot, kind, bout)


def test_a_heel_strike_at_a_bouts_start_too_close_to_the_next_is_dropped() -> None:
    # what a side-view track gave at the start of a stroke trial: l 1.08, r 1.14
    bout = Bout(20, 80, F, L)  # 1.0 .. 3.95 s
    events = [_ev(1.08, "left"), _ev(1.14, "right"), _ev(1.32, "left", TOE_OFF),
              _ev(1.66, "left"), _ev(2.11, "right"), _ev(2.62, "left")]  # fmt: skip
    out = drop_close_heel_strikes(events, [bout], FPS)
    assert [(e.t, e.foot) for e in out if e.kind == HEEL_STRIKE] == [
        (1.14, "right"), (1.66, "left"), (2.11, "right"), (2.62, "left")
    ]  # fmt: skip
    assert any(e.kind == TOE_OFF for e in out)  # toe-offs are left alone


def test_at_a_bouts_end_the_later_one_goes_and_real_steps_stay() -> None:
    bout = Bout(0, 60, F, L)  # 0 .. 2.95 s
    events = [_ev(0.5, "left"), _ev(1.0, "right"), _ev(1.5, "left"), _ev(2.78, "right"),
              _ev(2.9, "left")]  # fmt: skip
    out = drop_close_heel_strikes(events, [bout], FPS)
    assert [e.t for e in out] == [0.5, 1.0, 1.5, 2.78]
    # a short but possible step (a limp: 0.3 s) and close strikes in different bouts stay
    limp = [_ev(0.5, "left"), _ev(0.5 + MIN_STEP_S + 0.05, "right"), _ev(1.5, "left")]
    assert drop_close_heel_strikes(limp, [bout], FPS) == limp
    two = [_ev(1.0, "left", bout=0), _ev(1.1, "right", bout=1)]
    assert drop_close_heel_strikes(two, [Bout(0, 21, F, L), Bout(21, 60, F, L)], FPS) == two
