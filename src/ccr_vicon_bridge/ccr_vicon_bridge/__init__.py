"""Motion-capture marker sources and the marker-to-midpoint bridge node."""
