"""Path and trajectory planning (paper §III): vertical maneuver and online 3D path."""

from auvtrack.planning.online import OnlinePlanner, plan_path
from auvtrack.planning.path import PathSamples, QuinticPath
from auvtrack.planning.quintic import RestToRestQuintic, vertical_duration
from auvtrack.planning.reference import TABLE_I, Reference, mission_reference, paper_reference, plan_mission
from auvtrack.planning.timing import ArcLength, PathTiming, SpeedProfile, TimeLaw, time_law_from_speed, time_path
from auvtrack.planning.window import solve_window, window_matrix

__all__ = [
    "ArcLength",
    "PathTiming",
    "Reference",
    "SpeedProfile",
    "TABLE_I",
    "TimeLaw",
    "mission_reference",
    "paper_reference",
    "plan_mission",
    "time_law_from_speed",
    "time_path",
    "OnlinePlanner",
    "PathSamples",
    "QuinticPath",
    "RestToRestQuintic",
    "plan_path",
    "solve_window",
    "vertical_duration",
    "window_matrix",
]
