"""Paper Section IV: activity-based semantic reasoning (path, entrance/exit, crossing, sidewalk)."""
