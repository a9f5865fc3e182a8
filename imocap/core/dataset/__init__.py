"""Pose-training sequence sets: built from real mocap and procedural motion (:mod:`.build`, ``imocap data build``)
and augmented (:mod:`.augment`).
"""
