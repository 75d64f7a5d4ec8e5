"""auvtrack.control."""
