"""Path and trajectory planning (paper §III): vertical maneuver and online 3D path."""

from auvtrack.planning.online import OnlinePlanner, plan_path
from auvtrack.planning.path import PathSamples, QuinticPath
from auvtrack.planning.quintic import RestToRestQuintic, vertical_duration
from auvtrack.planning.window import solve_window, window_matrix

__all__ = [
    "OnlinePlanner",
    "PathSamples",
    "QuinticPath",
    "RestToRestQuintic",
    "plan_path",
    "solve_window",
    "vertical_duration",
    "window_matrix",
]
