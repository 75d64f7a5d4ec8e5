"""auvtrack: discrete-time AUV trajectory tracking (online quintic planning, computed torque, GESO)."""

__version__ = "0.1.0"

