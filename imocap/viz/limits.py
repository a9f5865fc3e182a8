"""Swing maps of the learned joint limits with a session's trajectory drawn over them (cf. thesis Fig. 6.7/6.10)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from imocap.core.body.joints import JOINT_NAMES  # noqa: E402
from imocap.core.limits.axes import swing_twist_of_poses  # noqa: E402
from imocap.core.limits.maps import LimitMaps  # noqa: E402


def swing_maps_png(joint_rotvec: np.ndarray, maps: LimitMaps, joints: tuple[int, ...], out: str | Path) -> Path:
    """PNG: per joint, the learned swing region (grey) and the session's (s1, s2) in degrees (red)."""
    cols = 5
    rows = int(np.ceil(len(joints) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.0 * rows), squeeze=False)
    params = np.degrees(swing_twist_of_poses(joint_rotvec, joints))
    for ax, j in zip(axes.flat, joints, strict=False):
        occ = maps.occupied[maps.slot(j)]
        ax.imshow(occ.T, origin="lower", extent=(-180, 180, -180, 180), cmap="Greys", vmin=0, vmax=1.5)
        ax.plot(params[:, j, 0], params[:, j, 1], ".", color="tab:red", ms=1.5)
        i, k = np.nonzero(occ)
        pad = 20
        lo = min(i.min() - 180, params[:, j, 0].min()) - pad, min(k.min() - 180, params[:, j, 1].min()) - pad
        hi = max(i.max() - 179, params[:, j, 0].max()) + pad, max(k.max() - 179, params[:, j, 1].max()) + pad
        ax.set_xlim(max(lo[0], -180), min(hi[0], 180))
        ax.set_ylim(max(lo[1], -180), min(hi[1], 180))
        ax.set_title(JOINT_NAMES[j], fontsize=9)
        ax.set_xlabel("s1 (°)", fontsize=7)
        ax.set_ylabel("s2 (°)", fontsize=7)
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[len(joints) :]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out
