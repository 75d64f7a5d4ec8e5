"""auvtrack.control.laws."""
