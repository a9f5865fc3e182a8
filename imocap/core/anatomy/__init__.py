"""Anatomy (thesis ch. 5, §7.4.4): sensor orientations → body-segment orientations and joint angles.

Modules:

- :mod:`.calibration` — :class:`~.calibration.AnatomyCalibration` (R^{B_iS_i}, R^{GI_i}, eq. 7.2a–b
  ``apply``, versioned JSON), :func:`~.calibration.calibrate_static` (I-pose) and
  :func:`~.calibration.calibrate_functional` (I-pose + movements, eq. 5.3–5.7),
  :class:`~.calibration.CalibrationRejected` (a sentence a clinician understands).
- :mod:`.reference` — the I-pose segment orientations from the body model; heading helpers.
- :mod:`.stillness` — mean orientation, motion spread, still-window detection (files).
- :mod:`.capture` — the live I-pose capture buffer for the service's guided calibration.
- :mod:`.drift` — neutral-pose detection and per-segment earth-heading correction (eq. 5.8–5.10);
  parameters, per-subject state, events.
- :mod:`.timeline` — :class:`~.timeline.SegmentTracker` (streaming, 60-Hz grid of hub time, slerp,
  σ, stale) and :func:`~.timeline.segments_from_orientations` (batch).
- :mod:`.joint_angles` — adjacent-pair table, Euler XYZ (Fig. 5.5) and ISB sequences, σ.
- :mod:`.segment_file`, :mod:`.offline` — the segment file and ``imocap anatomy run``.

Pure numpy/scipy: no bus, no onnxruntime, no torch.
"""
