"""The body model: the SMPL 24-joint tree (:mod:`.joints`), the rest skeleton from stature (:mod:`.skeleton`),
motions (:mod:`.motion`), forward kinematics (:mod:`.kinematics`) and the six sensor sites (:mod:`.sites`).
"""
