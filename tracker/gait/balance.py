"""A personal dynamic balance indicator from episode gait parameters.

The paper asks for a "personal dynamic balance indicator": one number a
caregiver can follow, but explainable. `assess_balance` builds it from the
gait parameters (spec section 5) that carry published fall-risk evidence,
each judged twice:

1. **against published thresholds** (absolute sub-score, 100 = on the
   healthy side of the "good" bound, 40 at the "poor" bound, 0 well beyond);
2. **against the person's own baseline**, the median of their episodes of
   the previous weeks: a worsening larger than the meaningful change costs up
   to `MAX_PERSONAL_PENALTY` points, so a decline shows before an absolute
   threshold is crossed.

The score is the weighted mean of the components that could be measured;
with too little data it is ``None`` and the level is ``"not enough data"``.

Evidence and thresholds (see `COMPONENTS`):

- **Gait speed** ``speed_mps``. Studenski S, et al. Gait speed and survival
  in older adults. JAMA 2011;305(1):50-58: speeds < 0.8 m/s go with a below
  median life expectancy, >= 1.0 m/s with better than expected survival.
  Montero-Odasso M, et al. Gait velocity as a single predictor of adverse
  events in healthy seniors aged 75 years and older. J Gerontol A Biol Sci
  Med Sci 2005;60(10):1304-1309: slow gait (< 0.7 m/s) predicted falls,
  hospitalisation and death; >= 1.0 m/s was the low-risk group. Meaningful
  change 0.1 m/s: Perera S, et al. J Am Geriatr Soc 2006;54(5):743-749.
  Bounds: good >= 1.0, poor < 0.8 m/s.
- **Stride-time variability** ``stride_time_cv_pct``. Hausdorff JM, Rios DA,
  Edelberg HK. Gait variability and fall risk in community-living older
  adults: a 1-year prospective study. Arch Phys Med Rehabil
  2001;82(8):1050-1056: stride-time variability predicted future falls;
  healthy older adults walk with a CV of about 2-3 %, fallers above ~4 %.
  Bounds: good <= 3 %, poor > 4 %; meaningful change +1 point.
- **Double support** ``double_support_pct``. Verghese J, Holtzer R, Lipton
  RB, Wang C. Quantitative gait markers and incident fall risk in older
  adults. J Gerontol A Biol Sci Med Sci 2009;64(8):896-901: longer double
  support (and swing variability) predicted incident falls. Normative older
  adult values (Hollman JH, McDade EM, Petersen RC. Normative spatiotemporal
  gait parameters in older adults. Gait Posture 2011;34(1):111-118) are
  around 25-30 % of the cycle. Bounds (ours, from those ranges, not a
  validated cut-off): good <= 30 %, poor > 35 %; meaningful change +3 points.
- **Step width** ``step_width_m``. A wider base of support is a cautious,
  fear-of-falling gait: Maki BE. Gait changes in older adults: predictors
  of falls or indicators of fear? J Am Geriatr Soc 1997;45(3):313-320;
  Brach JS, et al. J Neuroeng Rehabil 2005;2:21 (step width and its
  variability vs fall history). Typical older adults step about 0.08-0.12 m
  wide (Hollman 2011). Bounds (ours): good <= 0.14 m, poor > 0.18 m;
  meaningful change +0.02 m. The weakest evidence, so the smallest weight.
- **Step-length asymmetry** ``step_asymmetry_pct``. Patterson KK, Gage WH,
  Brooks D, Black SE, McIlroy WE. Evaluation of gait symmetry after stroke: a
  comparison of current methods and recommendations for standardization.
  Gait Posture 2010;31(2):241-246: healthy adults' step-length ratios stay
  within about 1.06-1.08 (i.e. ~6-8 %). Bounds: good <= 5 %, poor > 10 %;
  meaningful change +3 points.

Recent values are the median over the judged episodes (those with
``quality`` below `MIN_QUALITY` are left out); baseline values the median
over the baseline episodes, used only when at least
`MIN_BASELINE_EPISODES` of them measured that parameter.

Recommended use::

    from gaitwatch.tracker.gait.balance import assess_balance
    result = assess_balance(todays_gait_dicts, previous_weeks_gait_dicts).to_dict()
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

logger = logging.getLogger(__name__)

#: Episodes with a lower ``quality`` are not judged (the track is not trusted).
MIN_QUALITY = 0.3
#: Baseline episodes needed before a parameter is compared with the person's own median.
MIN_BASELINE_EPISODES = 5
#: Components (by weight) that must be measured before a score is given.
MIN_WEIGHT_FRACTION = 0.5
#: Most points a worsening against the baseline costs one component.
MAX_PERSONAL_PENALTY = 30.0
#: Score bounds of the levels: >= good is "good", >= moderate "moderate", else "poor".
LEVELS = {"good": 70.0, "moderate": 45.0}


@dataclass(frozen=True)
class Component:
    """One parameter of the indicator: bounds, direction, meaningful change, weight, evidence."""

    name: str
    key: str
    good: float
    poor: float
    higher_is_better: bool
    meaningful_change: float
    weight: float
    source: str


COMPONENTS: tuple[Component, ...] = (
    Component(
        "gait speed", "speed_mps", 1.0, 0.8, True, 0.1, 0.35,
        "Studenski et al. 2011 JAMA 305:50; Montero-Odasso et al. 2005 J Gerontol A 60:1304; "
        "meaningful change: Perera et al. 2006 JAGS 54:743",
    ),
    Component(
        "stride-time variability", "stride_time_cv_pct", 3.0, 4.0, False, 1.0, 0.25,
        "Hausdorff et al. 2001 Arch Phys Med Rehabil 82:1050",
    ),
    Component(
        "double support", "double_support_pct", 30.0, 35.0, False, 3.0, 0.15,
        "Verghese et al. 2009 J Gerontol A 64:896; "
        "normative: Hollman et al. 2011 Gait Posture 34:111",
    ),
    Component(
        "step width", "step_width_m", 0.14, 0.18, False, 0.02, 0.10,
        "Maki 1997 JAGS 45:313; Brach et al. 2005 J Neuroeng Rehabil 2:21; Hollman et al. 2011",
    ),
    Component(
        "step-length asymmetry", "step_asymmetry_pct", 5.0, 10.0, False, 3.0, 0.15,
        "Patterson et al. 2010 Gait Posture 31:241",
    ),
)  # fmt: skip


@dataclass
class BalanceAssessment:
    """The indicator, its components, thresholds and baseline; see `to_dict`."""

    score: float | None
    level: str
    components: list[dict[str, Any]]
    thresholds: dict[str, Any]
    baseline: dict[str, Any]
    enough_data: bool
    explanation: str
    recent_episodes: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: score, level, components, thresholds, baseline, enough_data, explanation."""
        return {
            "score": self.score,
            "level": self.level,
            "components": [dict(c) for c in self.components],
            "thresholds": dict(self.thresholds),
            "baseline": dict(self.baseline),
            "enough_data": self.enough_data,
            "explanation": self.explanation,
            "recent_episodes": self.recent_episodes,
        }


def _trusted(ep: Mapping[str, Any]) -> bool:
    """An episode without ``quality`` is trusted; one below `MIN_QUALITY` is not."""
    q = ep.get("quality")
    return not (q is not None and _finite(q) and float(q) < MIN_QUALITY)


def _values(episodes: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    out = []
    for ep in episodes:
        if not _trusted(ep):
            continue
        v = ep.get(key)
        if v is not None and _finite(v):
            out.append(float(v))
    return out


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _median(xs: Sequence[float]) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def absolute_score(c: Component, value: float) -> float:
    """0..100: 100 on the healthy side of ``good``, 40 at ``poor``, 0 two thirds further on.

    ``score = clip(100 - 60 * (x - good) / (poor - good), 0, 100)`` (the same
    formula serves both directions because ``poor - good`` carries the sign).
    """
    s = 100.0 - 60.0 * (value - c.good) / (c.poor - c.good)
    return max(0.0, min(100.0, s))


def personal_penalty(c: Component, value: float, baseline: float | None) -> float:
    """Points lost for worsening against the baseline: 0 within one meaningful change,
    rising linearly to `MAX_PERSONAL_PENALTY` at three meaningful changes."""
    if baseline is None:
        return 0.0
    worse = (baseline - value) if c.higher_is_better else (value - baseline)
    excess = worse / c.meaningful_change - 1.0
    return max(0.0, min(MAX_PERSONAL_PENALTY, MAX_PERSONAL_PENALTY * excess / 2.0))


def _status(c: Component, value: float) -> str:
    better = value >= c.good if c.higher_is_better else value <= c.good
    worse = value < c.poor if c.higher_is_better else value > c.poor
    return "good" if better else ("poor" if worse else "moderate")


def _level(score: float) -> str:
    return (
        "good" if score >= LEVELS["good"] else "moderate" if score >= LEVELS["moderate"] else "poor"
    )


def assess_balance(
    recent: Sequence[Mapping[str, float | int | None]],
    baseline: Sequence[Mapping[str, float | int | None]],
) -> BalanceAssessment:
    """Judge the balance of ``recent`` episodes against thresholds and the person's baseline.

    Parameters
    ----------
    recent : sequence of mappings
        The section-5 parameter dicts of the episodes judged (one episode, or
        one day's); null/absent values are skipped.
    baseline : sequence of mappings
        The parameter dicts of the person's previous weeks.

    Returns
    -------
    BalanceAssessment
        ``to_dict()`` gives score (0..100, higher = better balance, or None),
        level ("good", "moderate", "poor", "not enough data"), the components
        with value, threshold, baseline, change and evidence, the thresholds,
        the baseline medians and a plain-language explanation.

    Examples
    --------
    >>> a = assess_balance([{"speed_mps": 1.2, "stride_time_cv_pct": 2.0}], [])
    >>> a.level, a.score
    ('good', 100.0)
    >>> assess_balance([], []).level
    'not enough data'
    """
    components: list[dict[str, Any]] = []
    base_summary: dict[str, Any] = {}
    n_recent = sum(1 for ep in recent if _trusted(ep))
    total_w = sum(c.weight for c in COMPONENTS)
    got_w = 0.0
    weighted = 0.0
    notes: list[str] = []
    for c in COMPONENTS:
        vals = _values(recent, c.key)
        bvals = _values(baseline, c.key)
        value = _median(vals)
        base = _median(bvals) if len(bvals) >= MIN_BASELINE_EPISODES else None
        base_summary[c.key] = base
        row: dict[str, Any] = {
            "name": c.name,
            "key": c.key,
            "value": value,
            "threshold": {"good": c.good, "poor": c.poor,
                          "better": "higher" if c.higher_is_better else "lower"},
            "baseline": base,
            "change_pct": None,
            "status": "no data",
            "trend": "no baseline" if base is None else "stable",
            "score": None,
            "weight": c.weight,
            "source": c.source,
            "episodes": len(vals),
        }  # fmt: skip
        if value is not None:
            a = absolute_score(c, value)
            pen = personal_penalty(c, value, base)
            s = max(0.0, a - pen)
            row["status"] = _status(c, value)
            row["score"] = round(s, 1)
            if base is not None:
                if base != 0:
                    row["change_pct"] = round(100.0 * (value - base) / abs(base), 1)
                delta = value - base
                worse = -delta if c.higher_is_better else delta
                if worse > c.meaningful_change:
                    row["trend"] = "worse"
                    notes.append(f"{c.name} is worse than the usual {base:.3g} ({value:.3g})")
                elif -worse > c.meaningful_change:
                    row["trend"] = "better"
            if row["status"] != "good":
                side = "below" if c.higher_is_better else "above"
                bound = c.good if row["status"] == "moderate" else c.poor
                notes.append(f"{c.name} {value:.3g} is {side} {bound:g} ({row['status']})")
            got_w += c.weight
            weighted += c.weight * s
        components.append(row)
    base_summary["episodes"] = len(baseline)
    enough = n_recent > 0 and got_w >= MIN_WEIGHT_FRACTION * total_w
    if enough:
        score: float | None = round(weighted / got_w, 1)
        level = _level(weighted / got_w)
        parts = "; ".join(notes) if notes else "every measured component is in its healthy range"
        baseline_note = (
            "" if any(r["baseline"] is not None for r in components)
            else f" No personal baseline yet (needs {MIN_BASELINE_EPISODES} earlier episodes)."
        )  # fmt: skip
        explanation = f"Balance {level} ({score:.0f}/100): {parts}.{baseline_note}"
    else:
        score, level = None, "not enough data"
        measured = [r["name"] for r in components if r["value"] is not None]
        explanation = (
            "Not enough data: "
            + (f"only {', '.join(measured)} measured" if measured else "no usable episode")
            + f" (need components worth {MIN_WEIGHT_FRACTION:.0%} of the weight, e.g. gait speed "
            "and stride-time variability, from episodes of quality >= "
            f"{MIN_QUALITY})."
        )
    thresholds: dict[str, Any] = {
        c.key: {"good": c.good, "poor": c.poor,
                "better": "higher" if c.higher_is_better else "lower",
                "meaningful_change": c.meaningful_change, "weight": c.weight}
        for c in COMPONENTS
    }  # fmt: skip
    thresholds["levels"] = dict(LEVELS)
    thresholds["min_quality"] = MIN_QUALITY
    thresholds["min_baseline_episodes"] = MIN_BASELINE_EPISODES
    return BalanceAssessment(
        score, level, components, thresholds, base_summary, enough, explanation, n_recent
    )
