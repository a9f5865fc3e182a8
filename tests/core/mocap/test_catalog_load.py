"""Catalog of the shared data (splits, minutes) and load_motion's provenance."""

from __future__ import annotations

import pytest

from imocap.core.mocap.catalog import catalog, split_minutes
from imocap.core.mocap.datasets import CMU_ACKNOWLEDGEMENT, HDM05_ACKNOWLEDGEMENT, rate_of, split_of
from imocap.core.mocap.load import find_asf, load_motion


def test_split_rule_is_by_subject_with_hdm05_mm_and_tr_as_test():
    assert split_of("hdm05/mm/HDM_mm_squat1Reps_037_120.amc.xz") == "test"
    assert split_of("hdm05/tr/HDM_tr_grabHighR_025_120.amc.xz") == "test"
    assert split_of("hdm05/dg/x.amc.xz") == "val" and split_of("cmu_amc/13/13_11.amc.xz") == "val"
    assert split_of("hdm05/bd/x.amc.xz") == "train" and split_of("cmu_dance_bvh/salsa/01.bvh.xz") == "train"
    assert rate_of("cmu_dance_bvh/salsa/01.bvh.xz") == 60.0 and rate_of("cmu_dance_bvh/indian/04.bvh.xz") == 120.0


def _manifest_rows(mocap_root) -> list[dict[str, str]]:
    import csv

    with open(mocap_root / "MANIFEST.tsv", newline="") as f:
        return [r for r in csv.DictReader(f, delimiter="\t") if r["path"].endswith((".amc.xz", ".bvh.xz"))]


def test_catalog_covers_the_manifest_and_only_hdm05_mm_tr_are_test(mocap_root):
    """The MANIFEST is the authority (the shared data grows: 439 clips in Dec 2026, 547 after its extension)."""
    clips = catalog()
    rows = _manifest_rows(mocap_root)
    assert sorted(c.rel for c in clips) == sorted(r["path"] for r in rows)
    test = [c for c in clips if c.split == "test"]
    assert {c.rel.split("/")[1] for c in test} == {"mm", "tr"} and all(c.dataset == "hdm05" for c in test)
    assert len(test) == sum(r["path"].startswith(("hdm05/mm/", "hdm05/tr/")) for r in rows)
    mins = split_minutes(clips)
    # MANIFEST minutes count the dance set's added T-pose frames (one a file); ours do not.
    tpose_min = sum((c.frames - c.motion_frames) / c.rate_hz / 60 for c in clips)
    assert sum(mins.values()) + tpose_min == pytest.approx(sum(float(r["minutes"]) for r in rows), abs=0.05)
    assert mins["test"] == pytest.approx(3.65, abs=0.01)  # the HDM05 test actors mm and tr: unchanged
    assert set(mins) == {"train", "val", "test"} and mins["val"] > 1.0 and mins["train"] > 30.0


def test_load_motion_finds_the_asf_and_attaches_source_and_licence(mocap_root):
    assert find_asf(mocap_root / "cmu_amc/13/13_11.amc.xz").name == "13.asf.xz"
    assert find_asf(mocap_root / "hdm05/bd/HDM_bd_squat1Reps_001_120.amc.xz").name == "HDM_bd.asf.xz"
    cmu = load_motion(mocap_root / "cmu_amc/02/02_01.amc.xz")
    assert CMU_ACKNOWLEDGEMENT in cmu.licence and "mocap.cs.cmu.edu" in cmu.licence
    assert cmu.name == "cmu_amc/02/02_01" and cmu.meta["split"] == "train" and cmu.rate_hz == 60.0
    hdm = load_motion(mocap_root / "hdm05/bd/HDM_bd_squat1Reps_001_120.amc.xz")
    assert "CC BY-SA 3.0" in hdm.licence and HDM05_ACKNOWLEDGEMENT in hdm.licence
    assert "Technical Report CG-2007-2" in hdm.licence and hdm.meta["subject"] == "bd"
    dance = load_motion(mocap_root / "cmu_dance_bvh/martial/05.bvh.xz")
    assert "Hahne" in dance.source and CMU_ACKNOWLEDGEMENT in dance.licence
