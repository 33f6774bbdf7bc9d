"""Quality metrics against ground truth (detection, tracking, activity, semantic layers)."""
