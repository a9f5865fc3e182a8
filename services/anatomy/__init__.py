"""The anatomy service: sensor orientations → body-segment orientations and joint angles (thesis ch. 5)."""
