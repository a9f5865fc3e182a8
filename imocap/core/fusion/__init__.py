"""Sensor fusion, thesis ch. 4: EKF#2 (adaptive covariances, online calibration) and the EKF#1 baseline.

Offline use: :func:`imocap.core.fusion.run.run_filter` (arrays) or ``imocap fusion run`` (files).
Parameters: :mod:`~imocap.core.fusion.params`; state: :mod:`~imocap.core.fusion.state`; the
algorithm, readable: :mod:`~imocap.core.fusion.ekf2_reference`; fast: :mod:`~imocap.core.fusion.ekf2`.
docs/fusion.md describes every step, parameter and choice.
"""
