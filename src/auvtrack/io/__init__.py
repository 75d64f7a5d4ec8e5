"""auvtrack.io."""
