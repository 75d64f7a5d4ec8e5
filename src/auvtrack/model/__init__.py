"""auvtrack.model."""
