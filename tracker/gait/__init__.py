"""Gait analysis: events, steps, strides, episode parameters (spec section 5) and balance.

Recommended use::

    from gaitwatch.tracker.gait import analyze_gait
    from gaitwatch.tracker.gait.balance import assess_balance
"""

from gaitwatch.tracker.gait.analysis import GaitAnalysis, analyze_gait
from gaitwatch.tracker.gait.parameters import PARAMETER_KEYS

__all__ = ["PARAMETER_KEYS", "GaitAnalysis", "analyze_gait"]
