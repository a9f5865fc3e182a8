"""Per-joint discriminators (thesis §6.5.2) at run time: plain-numpy MLPs, no torch.

Each joint has one MLP (s1, s2, τ)/π [3] → tanh hidden [h] → logit; valid when the logit > 0.
Weights are stored in one npz (``imocap train limits`` writes it): for each SMPL joint j the arrays
``w1_j`` [3, h], ``b1_j`` [h], ``w2_j`` [h], ``b2_j`` [].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.limits.axes import swing_twist_of_poses

#: The discriminators shipped in the repository (rebuilt by ``imocap train limits``).
DEFAULT_NETS_PATH = Path(__file__).with_name("nets.npz")


@dataclass
class JointNet:
    """One joint's MLP: w1 [3, h], b1 [h], w2 [h], b2 (scalar)."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: float

    def logit(self, params: np.ndarray) -> np.ndarray:
        """[...] logits of (s1, s2, τ) [..., 3] rad (> 0: valid)."""
        h = np.tanh((np.asarray(params, dtype=float) / np.pi) @ self.w1 + self.b1)
        return h @ self.w2 + self.b2


@dataclass
class LimitNets:
    """The discriminator of each joint, keyed by SMPL joint index."""

    nets: dict[int, JointNet]

    @property
    def joints(self) -> tuple[int, ...]:
        return tuple(sorted(self.nets))

    def is_valid(self, joint: int, params: np.ndarray) -> np.ndarray:
        """bool [...]: the discriminator of ``joint`` at (s1, s2, τ) [..., 3] rad."""
        if joint not in self.nets:
            raise ValueError(f"joint {joint} has no discriminator")
        return self.nets[joint].logit(params) > 0

    def valid_poses(self, joint_rotvec: np.ndarray) -> np.ndarray:
        """bool [T, len(joints)] for poses [T, 24, 3] rad."""
        params = swing_twist_of_poses(joint_rotvec, self.joints)
        return np.stack([self.is_valid(j, params[:, j]) for j in self.joints], axis=1)

    def save(self, path: Path) -> None:
        arrays = {}
        for j, n in self.nets.items():
            arrays.update({f"w1_{j}": n.w1, f"b1_{j}": n.b1, f"w2_{j}": n.w2, f"b2_{j}": np.float64(n.b2)})
        np.savez_compressed(path, **{k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()})

    @classmethod
    def load(cls, path: Path = DEFAULT_NETS_PATH) -> LimitNets:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no joint-limit discriminators at {path}: train them with 'imocap train limits'")
        with np.load(path) as z:
            joints = sorted(int(k[3:]) for k in z.files if k.startswith("w1_"))
            nets = {j: JointNet(z[f"w1_{j}"], z[f"b1_{j}"], z[f"w2_{j}"], float(z[f"b2_{j}"])) for j in joints}
        return cls(nets)
