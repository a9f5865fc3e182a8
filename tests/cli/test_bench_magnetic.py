"""``imocap bench pose --magnetic``: the perturbation is where and as strong as documented; bad options explained."""

from __future__ import annotations

import numpy as np

from imocap.bench.pose_magnetic import EVENT_S, MAGNET_PEAK_UT, perturbation_events, perturbed_environment
from imocap.cli.main import main


def test_approaches_stay_in_the_clip_cover_the_sensors_and_magnets_peak_at_100_to_500_ut():
    start, end = 3.5, 23.5
    events = perturbation_events(start, end, 6, seed=11)
    assert len(events) == 10 and {e.sensor for e in events} == set(range(6))
    for e in events:
        assert start <= e.t_center_s - e.duration_s / 2 and e.t_center_s + e.duration_s / 2 <= end
        assert e.duration_s <= EVENT_S
    t = np.array([e.t_center_s for e in events])
    pos = np.zeros((1, 6, 3))
    for e in events:
        peak = np.linalg.norm(e.field(pos, t[[events.index(e)]], np.zeros(3))[0, e.sensor])
        if e.kind == "magnet":
            assert MAGNET_PEAK_UT[0] - 1e-6 <= peak <= MAGNET_PEAK_UT[1] + 1e-6
    env = perturbed_environment(start, end, 6, seed=11)
    still = env.field(np.zeros((2, 6, 3)) + [0, 0, 1.0], np.array([0.0, 3.0]))  # the I-pose: no approach yet
    assert np.allclose(still[0], still[1])


def test_bench_magnetic_explains_what_it_needs(capsys):
    for args in (["--magnetic"], ["--magnetic", "--mode", "pipeline", "--rate", "30"]):
        assert main(["bench", "pose", "--no-speed", *args]) == 2
        assert "--mode pipeline" in capsys.readouterr().err
