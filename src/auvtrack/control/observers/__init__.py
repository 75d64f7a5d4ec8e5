"""auvtrack.control.observers."""
