"""Xsens MVNX import (MVNX versions 3 and 4, the XML that Xsens MVN exports).

Modules:

- :mod:`.labels` — MVN's 23 segments, 17 sensor locations and 22 joints; how they map to our sensor
  names, SMPL segments and joints (docs/formats.md has the table); MVN's world frame and ours.
- :mod:`.reader` — :func:`~.reader.read_mvnx`: the file → :class:`~.reader.MvnxData` (MVN's frames, as
  stored) with clear errors for what is missing.
- :mod:`.convert` — MVN's data → our orientation-level recording (ENU, sensor frame) and the reference
  (MVN's segment orientations and joint angles); the files ``imocap import mvnx`` writes.

Written from the public description of the format (Xsens MVN user manual, MVNX section); no Xsens code.
"""
