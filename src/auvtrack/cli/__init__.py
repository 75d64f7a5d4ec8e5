"""auvtrack.cli."""
