"""Sensor calibration: the per-triad model ``y = S·x + b`` and its JSON file (:mod:`.triad`), which ingest and
fusion apply, and its estimation from a rigid-board protocol (thesis ch. 3; docs/calibration.md):

- simulation: :mod:`.board_motion` (protocol moves), :mod:`.board_sim` (N sensors with random truth);
- segmentation: :mod:`.segmentation` (rests, free falls, full turns), :mod:`.protocol_check`, :mod:`.labels`;
- weak linear models: :mod:`.weak_gyro` (3.5), :mod:`.weak_acc` (free fall, norm fit, 3.7), :mod:`.weak_mag`
  (3.9, 3.10), :mod:`.gyro_integration`, :mod:`.gauge`, the five learners :mod:`.weak_ensemble`,
  :mod:`.uncertainty`;
- methods and results: :mod:`.methods`, :mod:`.baselines`, :mod:`.result` (the extended file), :mod:`.report`,
  :mod:`.evaluation`. The two-tier model (§3.7) is in imocap.train.calibration.
"""
