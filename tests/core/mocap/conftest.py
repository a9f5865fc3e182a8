"""Fixtures for the mocap tests: the shared data folder (tests that need it skip without it)."""

from __future__ import annotations

import pytest

from imocap.core.mocap.datasets import mocap_dir


@pytest.fixture(scope="session")
def mocap_root():
    root = mocap_dir()
    if not (root / "MANIFEST.tsv").exists():
        pytest.skip(f"shared mocap data not found at {root} (set IMOCAP_DATA)")
    return root
