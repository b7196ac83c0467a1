"""APRIL sensing: SPmodel geometry of uncertain features, the active-sensing action
server and constraint-based recognition."""
