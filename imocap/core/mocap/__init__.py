"""Real motion capture onto the SMPL-style body: ASF/AMC and BVH readers, BVH writer, mapping files,
anti-aliased resampling, mirroring, retargeting, and the catalog of the shared data with its splits.

Entry points::

    from imocap.core.mocap import load_motion, catalog
    m = load_motion("../shared/data/mocap/cmu_amc/01/01_01.amc.xz")          # 60 Hz, source lengths
    m = load_motion(path, rate_hz=60.0, height_m=1.75)                       # retargeted to our body
    train = catalog(split="train")                                           # Clip list with minutes

See docs/data.md for the data, the split, licences and the mapping file format.
"""

from imocap.core.mocap.bvh import Bvh, motion_to_bvh, read_bvh, write_bvh
from imocap.core.mocap.catalog import Clip, catalog, split_minutes
from imocap.core.mocap.load import find_asf, load_motion, read_skeleton, read_source
from imocap.core.mocap.mapping import Mapping, MappingError, find_mapping, load_mapping
from imocap.core.mocap.mirror import mirror_motion
from imocap.core.mocap.resample import ResampleParams, resample_motion
from imocap.core.mocap.retarget import retarget

__all__ = [
    "Bvh",
    "Clip",
    "Mapping",
    "MappingError",
    "ResampleParams",
    "catalog",
    "find_asf",
    "find_mapping",
    "load_mapping",
    "load_motion",
    "mirror_motion",
    "motion_to_bvh",
    "read_bvh",
    "read_skeleton",
    "read_source",
    "resample_motion",
    "retarget",
    "split_minutes",
    "write_bvh",
]
