"""A recording replayed under another subject names the new subject everywhere: key, message, bundled batches."""

from __future__ import annotations

import numpy as np

from imocap.bus import codec, keys
from services.store.replay import _move


def test_a_moved_bundle_names_the_new_subject_in_its_key_its_message_and_each_batch():
    b = [codec.ImuSamples("clinic/p01", s, np.arange(3), np.zeros((3, 3)), np.zeros((3, 3)), np.ones((3, 3)))
         for s in ("head", "pelvis")]  # fmt: skip
    topic, data = _move(keys.imu_raw_bundle("clinic/p01"), codec.encode_imu_bundle("clinic/p01", b), "clinic/p02")
    assert topic == "mocap/clinic/p02/imu/raw"
    m = codec.ImuBundle.FromString(data)
    assert m.subject == "clinic/p02" and [x.subject for x in m.batches] == ["clinic/p02"] * 2
    assert [x.sensor for x in codec.decode(topic, data)] == ["head", "pelvis"]
    o = codec.encode(codec.Orientations("clinic/p01", "head", np.arange(2), np.tile([1.0, 0, 0, 0], (2, 1))))
    topic, data = _move(keys.imu_orientation("clinic/p01", "head"), o, "clinic/p02")
    assert topic == "mocap/clinic/p02/imu/head/orientation" and codec.decode(topic, data).subject == "clinic/p02"
