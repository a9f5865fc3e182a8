"""Walking: travels at the requested speed, feet alternate and do not slide, curves look like gait."""

from __future__ import annotations

import numpy as np
import pytest
from motion_helpers import contacts

from imocap.core.motion import channels as C
from imocap.core.motion import generate, make_subject
from imocap.core.motion.gait import default_cadence


def steady(m, margin_s=3.0):
    t = m.times_s
    return (t > margin_s) & (t < t[-1] - margin_s)


@pytest.mark.parametrize("speed", [0.8, 1.2, 1.5])
def test_pelvis_advances_at_the_requested_speed(speed):
    """Mean speed over the steady part within 3 % (the within-stride ±4 % fluctuation averages out)."""
    m = generate("walk", 16, seed=4, speed_m_s=speed)
    s = steady(m)
    t, z = m.times_s[s], m.root_pos[s, 2]
    v = np.polyfit(t, z, 1)[0]
    assert abs(v - speed) < 0.03 * speed
    assert np.abs(m.root_pos[s, 0]).max() < 0.05  # straight ahead, sway of a few cm only


def test_cadence_sets_step_length():
    m = generate("walk", 16, seed=1, speed_m_s=1.2, cadence_spm=100)
    assert np.isclose(m.meta["step_m"], 1.2 * 60 / 100)
    # Stride period from the left gait phase: 120/cadence s.
    ph = m.meta["phase_left"]
    wraps = np.nonzero(np.diff(ph) < -0.5)[0]
    periods = np.diff(wraps) / m.rate_hz
    assert np.allclose(periods, 1.2, atol=0.05)  # ±1 % stride-to-stride variability and frame rounding


def test_feet_alternate_and_stance_foot_does_not_slide():
    m = generate("walk", 16, seed=2, speed_m_s=1.3)
    sub = make_subject(2)
    P = contacts(m, sub)
    s = steady(m)[:-1]
    low = np.abs(P[..., 1]) < 1e-6  # contact points on the floor (stance points sit at exactly 0)
    on_l, on_r = low[:, :3].any(1), low[:, 3:].any(1)
    # Single support alternates: left-only and right-only periods take turns.
    state = np.where(on_l & ~on_r, 1, np.where(on_r & ~on_l, 2, 0))[steady(m)]
    seq = [x for i, x in enumerate(state) if x and (i == 0 or x != state[i - 1])]
    seq = [x for i, x in enumerate(seq) if i == 0 or x != seq[i - 1]]
    strides = (m.times_s[steady(m)][-1] - m.times_s[steady(m)][0]) * m.meta["cadence_spm"] / 120
    assert len(seq) >= 2 * int(strides) - 1
    assert all(a != b for a, b in zip(seq, seq[1:], strict=False))
    # A contact point on the floor in two consecutive frames does not move (no foot skating).
    v = np.linalg.norm(np.diff(P[..., [0, 2]], axis=0), axis=-1) * m.rate_hz
    both = low[1:] & low[:-1] & s[:, None]
    assert v[both].max() < 0.005  # m/s: planted points are solved exactly (heel, then ball pivots)


def test_joint_curves_look_like_walking():
    """Ranges over the steady stride at 1.3 m/s against normative gait (Winter): hip ~+30/−15°,
    knee ≥ 55° in swing, ankle plantarflexion at push-off, arms swinging opposite to the legs."""
    m = generate("walk", 16, seed=0, speed_m_s=1.3)
    s = steady(m)
    an = {k: np.rad2deg(v[s]) for k, v in C.anatomical_angles(m.joint_quats()).items()}
    hip, knee, ankle = an["left_hip_flexion"], an["left_knee_flexion"], an["left_ankle_dorsiflexion"]
    assert 25 < hip.max() < 45 and -30 < hip.min() < -5
    assert 55 < knee.max() < 75 and knee.min() < 20
    assert -35 < ankle.min() < -10 and ankle.max() < 30
    # Arm swing: left shoulder forward when the left hip is extended (anti-phase), correlation < −0.7.
    arm = np.rad2deg(C.anatomical_angles(m.joint_quats())["left_shoulder_extension"][s])
    assert np.corrcoef(-arm, hip)[0, 1] < -0.7
    bob = np.ptp(m.root_pos[s, 1])
    assert 0.02 < bob < 0.07  # pelvis vertical excursion, m


def test_turning_walk_changes_heading():
    m = generate("walk", 16, seed=0, speed_m_s=1.0, turn_deg_s=10.0)
    from imocap.core.motion.session import heading_of

    turned = np.rad2deg(heading_of(m, m.n_frames - 1))
    walking_s = 16 - m.meta["ramp_s"] - 120 / m.meta["cadence_spm"] * 1.5  # ramps and the still ends
    assert 0.7 * 10 * walking_s < turned < 10 * 16


def test_implausible_speed_and_cadence_are_refused():
    with pytest.raises(ValueError, match="running"):
        generate("walk", 10, speed_m_s=3.0)
    with pytest.raises(ValueError, match="choose a cadence between"):
        generate("walk", 10, speed_m_s=1.6, cadence_spm=60)
    assert 100 < default_cadence(1.3, 1.75) < 120


# Normative sagittal curves at comfortable speed in 5 % bins from heel strike (read from Winter,
# "Biomechanics and Motor Control of Human Movement", gait kinematics; hip shifted by −8° because
# clinical hip angles are measured from an anteriorly tilted pelvis, SMPL's from an upright one).
HIP_N = np.array([30, 28, 25, 20, 15, 10, 5, 1, -3, -7, -10, -9, -3, 7, 17, 26, 32, 34, 33, 31]) - 8
KNEE_N = np.array([5, 12, 18, 17, 13, 9, 6, 5, 6, 10, 18, 30, 42, 55, 63, 62, 52, 35, 17, 6])
ANKLE_N = np.array([0, -5, -3, 2, 5, 7, 8, 9, 10, 10, 5, -5, -15, -18, -10, -3, 0, 1, 1, 0])


def binned_curves(m, side="left"):
    s = steady(m)
    ph = m.meta[f"phase_{side}"][s]
    an = C.anatomical_angles(m.joint_quats())
    edges = np.linspace(0, 1, 21)
    out = []
    for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
        v = np.rad2deg(an[f"{side}_{name}"][s])
        out.append(np.array([v[(ph >= a) & (ph < b)].mean() for a, b in zip(edges[:-1], edges[1:], strict=True)]))
    return out


@pytest.mark.parametrize("speed,limit", [(0.8, 16.0), (1.3, 18.0)])
def test_walk_is_close_to_normative_curves(speed, limit):
    """RMS over hip, knee and ankle bins against normative gait: measured 14.6° at 0.8 m/s and 16.6° at
    1.3 m/s (22.3° at 1.6 m/s; seed 0, 1.75 m); the margin catches regressions. The known gap: stance
    knee flexion is larger than normal (see imocap/core/motion/gait.py)."""
    hip, knee, ankle = binned_curves(generate("walk", 12, seed=0, speed_m_s=speed, height_m=1.75))
    rms = np.sqrt(np.mean((hip - HIP_N) ** 2) + np.mean((knee - KNEE_N) ** 2) + np.mean((ankle - ANKLE_N) ** 2))
    assert rms < limit
