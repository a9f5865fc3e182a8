"""Sensor calibration: the per-triad model ``y = S·x + b`` and its JSON file (:mod:`.triad`), which ingest and
fusion apply. Estimating a calibration from recordings (thesis ch. 3) is planned (issue #18).
"""
