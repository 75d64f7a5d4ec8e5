"""auvtrack.sim."""
