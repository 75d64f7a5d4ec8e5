"""auvtrack.plants."""
