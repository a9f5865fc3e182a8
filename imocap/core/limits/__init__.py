"""Joint limits learned from motion capture (thesis ch. 6): swing–twist maps and their checks (numpy only).

``axes``: the limited joints, their twist axes and (s1, s2, τ) of SMPL poses; ``maps``: the look-up
maps (eq. 6.3–6.6) and ``is_valid``. Method and per-joint axes: docs/limits.md.
"""
