"""Paper Section III-A: pedestrian detection, tracking, global-frame transform, track aggregation."""
