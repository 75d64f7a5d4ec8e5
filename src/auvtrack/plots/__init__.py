"""auvtrack.plots."""
