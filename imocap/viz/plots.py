"""Pictures of sequences: skeleton stick figures, joint-angle curves and IMU signals (PNG via matplotlib).

Every function draws into a new figure, saves it to ``out`` and returns the path. The backend is
Agg (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from imocap.core import rotations as rot  # noqa: E402
from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES, PARENTS  # noqa: E402
from imocap.core.body.kinematics import motion_kinematics  # noqa: E402
from imocap.core.body.motion import R_ENU_FROM_SMPL, Motion  # noqa: E402
from imocap.core.recording import Recording  # noqa: E402

_LEFT, _RIGHT, _MID = "tab:blue", "tab:red", "0.3"

#: Joints whose angle curves are drawn by default: the limbs the six sensors see.
DEFAULT_ANGLE_JOINTS = ("left_hip", "left_knee", "right_hip", "right_knee", "left_shoulder", "left_elbow", "spine2")


def _bone_colour(j: int) -> str:
    name = JOINT_NAMES[j]
    return _LEFT if name.startswith("left") else _RIGHT if name.startswith("right") else _MID


def _save(fig, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _draw_skeleton(ax, pos: np.ndarray, lo, mid, half: float, height: float) -> None:
    """Bones of one frame's joint positions pos [24, 3] (ENU, m) in a 3D axis with equal scales."""
    for j in range(1, len(PARENTS)):
        a, b = pos[PARENTS[j]], pos[j]
        ax.plot(*np.stack([a, b]).T, color=_bone_colour(j), lw=2)
    ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half), zlim=(lo[2], lo[2] + height))
    ax.set_xticklabels([])
    ax.set_yticklabels([])
    ax.view_init(elev=12, azim=-60)
    ax.set_box_aspect((2 * half, 2 * half, height), zoom=1.2)  # equal scale on every axis


def plot_skeleton_frames(motion: Motion, out: str | Path, n_frames: int = 6) -> Path:
    """Stick figures of ``n_frames`` evenly spaced frames, drawn in ENU (z up), one 3D panel each."""
    _, pos = motion_kinematics(motion)  # [T, 24, 3] SMPL world
    pos = pos @ R_ENU_FROM_SMPL.T
    frames = np.linspace(0, motion.n_frames - 1, n_frames).round().astype(int)
    lo, hi = pos.reshape(-1, 3).min(0), pos.reshape(-1, 3).max(0)
    half = 0.5 * max(hi[:2] - lo[:2]) + 0.2  # m, horizontal half-width of every panel
    mid = 0.5 * (lo + hi)
    height = hi[2] - lo[2] + 0.1
    fig = plt.figure(figsize=(2.2 * n_frames, 4.0))
    for k, f in enumerate(frames):
        ax = fig.add_subplot(1, n_frames, k + 1, projection="3d")
        _draw_skeleton(ax, pos[f], lo, mid, half, height)
        ax.set_title(f"t = {f / motion.rate_hz:.2f} s", fontsize=9)
    fig.suptitle(f"{motion.name}: skeleton (ENU, blue = left)", fontsize=10)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.9, wspace=0)
    return _save(fig, out)


def plot_joint_angles(motion: Motion, out: str | Path, joints: tuple[str, ...] = DEFAULT_ANGLE_JOINTS) -> Path:
    """Each joint's parent-relative rotation as exp-map components (deg) over time."""
    t = motion.times_s
    fig, axes = plt.subplots(len(joints), 1, figsize=(9, 1.6 * len(joints)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], joints, strict=True):
        rv = np.degrees(motion.joint_rotvec[:, JOINT_INDEX[name]])
        for c, lab in enumerate("xyz"):
            ax.plot(t, rv[:, c], lw=1, label=lab)
        ax.plot(t, np.degrees(rot.angle(rot.from_rotvec(np.radians(rv)))), "k", lw=1, label="|angle|")
        ax.set_ylabel(f"{name}\n(deg)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(ncol=4, fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{motion.name}: joint rotations (exp-map, SMPL frame)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


def plot_imu(recording: Recording, out: str | Path, seconds: float | None = None) -> Path:
    """Accelerometer, gyroscope and magnetometer of every sensor: one row per sensor, one column per triad."""
    t = (recording.t_ns - recording.t_ns[0]) * 1e-9
    keep = slice(None) if seconds is None else t <= seconds
    S = len(recording.sensors)
    fig, axes = plt.subplots(S, 3, figsize=(12, 1.7 * S), sharex=True, squeeze=False)
    triads = (("acc", "m/s²"), ("gyr", "rad/s"), ("mag", "µT"))
    for s, name in enumerate(recording.sensors):
        for c, (key, unit) in enumerate(triads):
            ax = axes[s, c]
            data = getattr(recording, key)[keep, s]
            tt = t[keep]
            finite = np.isfinite(data[:, 0])
            for k, lab in enumerate("xyz"):
                ax.plot(tt[finite], data[finite, k], lw=0.7, label=lab)
            ax.grid(alpha=0.3)
            if s == 0:
                ax.set_title(f"{key} ({unit})", fontsize=9)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
    axes[0, 0].legend(ncol=3, fontsize=7, loc="upper right")
    for c in range(3):
        axes[-1, c].set_xlabel("time (s)")
    fig.suptitle(f"IMU signals, {S} sensors at {recording.rate_hz:g} Hz", fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


def plot_estimate(
    t_ns: np.ndarray,
    sensors,
    q_world_from_sensor: np.ndarray,
    cov: np.ndarray | None,
    flags: np.ndarray,
    flag_names: dict[str, int],
    out: str | Path,
) -> Path:
    """A fusion result over time, one column per sensor: heading/pitch/roll (ZYX, deg, unwrapped), the 1-σ of the
    orientation (deg, sqrt of the covariance's diagonal: about world x, y, z) and which flags were raised.

    t_ns [T]; q_world_from_sensor [T, S, 4]; cov [T, S, 3, 3] rad² or None; flags [T, S] bits named by
    flag_names ({name: bit})."""
    t = (np.asarray(t_ns) - t_ns[0]) / 1e9
    S = len(sensors)
    fig, axes = plt.subplots(3, S, figsize=(3.2 * S, 7.5), sharex=True, squeeze=False)
    raised = [(n, b) for n, b in flag_names.items() if b and np.any(flags & b)]
    for k, name in enumerate(sensors):
        ypr = np.degrees(np.unwrap(rot.as_euler(q_world_from_sensor[:, k], "ZYX"), axis=0))  # no ±180° jumps
        for i, lab in enumerate(("heading", "pitch", "roll")):
            axes[0, k].plot(t, ypr[:, i], lw=0.8, label=lab)
        axes[0, k].set_title(name, fontsize=9)
        if cov is not None:
            sd = np.degrees(np.sqrt(np.clip(np.diagonal(cov[:, k], axis1=-2, axis2=-1), 0, None)))
            for i, lab in enumerate(("σ x", "σ y", "σ z (heading)")):
                axes[1, k].plot(t, sd[:, i], lw=0.8, label=lab)
        for j, (_, bit) in enumerate(raised):
            on = (flags[:, k] & bit) != 0
            axes[2, k].fill_between(t, j, j + 0.8 * on, step="mid", lw=0)
        axes[2, k].set_yticks(np.arange(len(raised)) + 0.4)
        axes[2, k].set_yticklabels([n.lower() for n, _ in raised] if k == 0 else [], fontsize=7)
        axes[2, k].set_xlabel("s")
    axes[0, 0].set_ylabel("angle (deg, ZYX)")
    axes[1, 0].set_ylabel("1-σ (deg)")
    axes[0, 0].legend(fontsize=7)
    if cov is not None:
        axes[1, 0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out)


#: Joints whose angle curves a pose plot draws: the knees, hips and elbows.
POSE_ANGLE_JOINTS = ("left_knee", "right_knee", "left_hip", "right_hip", "left_elbow", "right_elbow")


def joint_angle_with_sigma(rotvec: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation angle θ = |r| (deg) of exp-maps r [..., 3] rad and its 1-σ (deg) to first order,
    σ_θ² = Σ_i (r_i/|r| · σ_i)² for independent components with σ [..., 3] rad."""
    r = np.asarray(rotvec, dtype=float)
    th = np.linalg.norm(r, axis=-1)
    u = r / np.maximum(th, 1e-9)[..., None]
    s = np.sqrt(np.sum((u * np.asarray(sigma, dtype=float)) ** 2, axis=-1))
    return np.degrees(th), np.degrees(s)


def plot_pose(
    t_ns: np.ndarray,
    joint_rotvec: np.ndarray,
    sigma_total: np.ndarray,
    out: str | Path,
    *,
    offsets: np.ndarray | None = None,
    truth_joint_rotvec: np.ndarray | None = None,
    n_frames: int = 6,
    joints: tuple[str, ...] = POSE_ANGLE_JOINTS,
    title: str = "pose",
) -> Path:
    """A pose file: skeleton frames with every joint's marker sized and coloured by its total σ (deg, norm of
    the three components), and the knee/hip/elbow rotation angles over time with ±1σ bands (and the truth
    when given).

    t_ns [T] ns; joint_rotvec, sigma_total, truth_joint_rotvec [T, 24, 3] rad; offsets [24, 3] m (default:
    the rest skeleton of a 1.75 m body). The root stays at the origin (a pose file has no translation)."""
    from imocap.core.body.kinematics import forward_kinematics
    from imocap.core.body.skeleton import rest_offsets

    rv = np.asarray(joint_rotvec, dtype=float)
    sig = np.asarray(sigma_total, dtype=float)
    T = rv.shape[0]
    if T == 0:
        raise ValueError("plot_pose: the pose file has no frames")
    t = (np.asarray(t_ns, dtype=np.int64) - int(t_ns[0])) * 1e-9
    _, pos = forward_kinematics(rot.from_rotvec(rv), rest_offsets() if offsets is None else offsets)
    pos = pos @ R_ENU_FROM_SMPL.T
    sig_deg = np.degrees(np.linalg.norm(sig, axis=-1))  # [T, 24]
    n_frames = max(1, min(n_frames, T))
    frames = np.linspace(0, T - 1, n_frames).round().astype(int)
    lo, hi = pos[frames].reshape(-1, 3).min(0), pos[frames].reshape(-1, 3).max(0)
    half = 0.5 * max(hi[:2] - lo[:2]) + 0.2
    mid = 0.5 * (lo + hi)
    height = hi[2] - lo[2] + 0.1
    vmax = max(float(np.nanpercentile(sig_deg, 99)), 1.0)
    fig = plt.figure(figsize=(max(2.4 * n_frames, 10), 4.5 + 1.3 * len(joints)))
    grid = fig.add_gridspec(
        1 + len(joints), n_frames, height_ratios=[3.6] + [1.0] * len(joints), left=0.07, right=0.9, top=0.95,
        bottom=0.05, hspace=0.25, wspace=0.0,
    )  # fmt: skip
    sc = None
    for k, f in enumerate(frames):
        ax = fig.add_subplot(grid[0, k], projection="3d")
        _draw_skeleton(ax, pos[f], lo, mid, half, height)
        sc = ax.scatter(*pos[f].T, s=8 + 120 * np.clip(sig_deg[f] / vmax, 0, 1), c=sig_deg[f], cmap="viridis",
                        vmin=0, vmax=vmax, depthshade=False)  # fmt: skip
        ax.set_title(f"t = {t[f]:.2f} s", fontsize=9)
    if sc is not None:
        top = fig.axes[0].get_position()
        cb = fig.colorbar(sc, cax=fig.add_axes((0.92, top.y0 + 0.1 * top.height, 0.012, 0.8 * top.height)))
        cb.set_label("total σ (deg, norm of 3 comp.)", fontsize=8)
    first = None
    for i, name in enumerate(joints):
        ax = fig.add_subplot(grid[1 + i, :], sharex=first)
        first = first or ax
        j = JOINT_INDEX[name]
        th, s = joint_angle_with_sigma(rv[:, j], sig[:, j])
        ax.fill_between(t, th - s, th + s, color="tab:orange", alpha=0.3, lw=0, label="±1σ")
        ax.plot(t, th, color="tab:orange", lw=1, label="estimate")
        if truth_joint_rotvec is not None:
            ax.plot(t, np.degrees(np.linalg.norm(truth_joint_rotvec[:, j], axis=-1)), "k", lw=0.8, label="truth")
        ax.set_ylabel(f"{name}\n(deg)", fontsize=8)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(ncol=3, fontsize=7, loc="upper right")
        if i == len(joints) - 1:
            ax.set_xlabel("time (s)")
        else:
            ax.tick_params(labelbottom=False)
    fig.suptitle(f"{title}: skeleton (ENU, blue = left; markers: total σ) and joint rotation angles", fontsize=10)
    return _save(fig, out)
