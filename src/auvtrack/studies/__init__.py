"""auvtrack.studies."""
