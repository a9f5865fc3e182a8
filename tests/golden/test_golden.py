"""The generators still produce the committed golden files (regenerate: tests/golden/regenerate.py)."""

import io
from pathlib import Path

import numpy as np
from golden_builders import arm_raise_imu, walk_bvh  # tests/golden is on sys.path (pytest rootdir-relative import)

HERE = Path(__file__).parent


def test_procedural_walk_bvh_matches_golden_text():
    assert walk_bvh().decode() == (HERE / "walk_1s.bvh").read_text()


def test_synthetic_imu_matches_golden_within_float32():
    new = np.load(io.BytesIO(arm_raise_imu()))
    old = np.load(HERE / "arm_raise_imu.npz")
    assert np.array_equal(new["t_ns"], old["t_ns"])
    for key in ("acc", "gyr", "mag", "q"):
        # float32 storage: 1e-6 relative plus an absolute floor of one float32 ulp at the signal's scale.
        assert np.allclose(new[key], old[key], rtol=1e-6, atol=1e-5, equal_nan=True), key
