"""imocap.train.limits: a tiny discriminator learns the knee's valid region well above chance."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from imocap.core.body.joints import JOINT_INDEX  # noqa: E402
from imocap.core.limits.maps import LimitMaps  # noqa: E402
from imocap.train.limits import LimitTrainParams, train_limits  # noqa: E402


def test_a_small_knee_discriminator_beats_chance_and_reports_table_6_1_rates():
    torch.set_num_threads(1)
    knee = JOINT_INDEX["left_knee"]
    p = LimitTrainParams(hidden=(4, 8), ensemble=1, samples=3000, epochs=10, batch=128)
    nets, report = train_limits(LimitMaps.load(), (knee,), p)
    r = report["left_knee"]
    assert r["hidden"] in (4, 8) and set(r["val_accuracy"]) == {"4", "8"}
    assert r["accuracy"] > 0.85
    assert r["accuracy"] + r["false_valid"] + r["false_invalid"] == pytest.approx(1.0)
    assert nets.joints == (knee,)
