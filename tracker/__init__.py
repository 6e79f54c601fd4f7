"""Pure computation: body model, cameras, rendering, likelihood, Interval Particle Filtering, gait.

Arrays in, arrays out: nothing here opens a file, a socket or a database.
The door is `Tracker` (an episode's silhouettes in, estimates and gait out)
with its `TrackerConfig`; callers reach nothing else of the tracker's insides.
"""

from gaitwatch.tracker.config import FrameEstimate, TrackerConfig
from gaitwatch.tracker.tracker import Bout, Tracker, TrackResult

__all__ = ["Bout", "FrameEstimate", "TrackResult", "Tracker", "TrackerConfig"]
