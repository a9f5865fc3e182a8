"""A full CMU-layout ASF skeleton and a random AMC, written by the tests (no shared data needed).

Bone names, hierarchy and dof lists are those of the CMU/HDM05 Acclaim skeleton; directions,
lengths and axes are round, hand-chosen values of the same kind (legs 20° outward, arms along
±x), so the shipped ``cmu_asf`` mapping fits it.
"""

from __future__ import annotations

import numpy as np

# name, parent, direction, length, axis (deg, XYZ), dofs
_LEFT = [
    ("lhipjoint", "root", (0.57, -0.75, 0.35), 2.4, (0, 0, 0), ""),
    ("lfemur", "lhipjoint", (0.34202, -0.939693, 0), 7.2, (0, 0, 20), "rx ry rz"),
    ("ltibia", "lfemur", (0.34202, -0.939693, 0), 7.4, (0, 0, 20), "rx"),
    ("lfoot", "ltibia", (0.07, -0.18, 0.98), 2.4, (-90, 0, 20), "rx rz"),
    ("ltoes", "lfoot", (0, 0, 1), 1.2, (-90, 0, 20), "rx"),
    ("lclavicle", "thorax", (0.94, 0.33, -0.09), 3.5, (0, 0, 0), "ry rz"),
    ("lhumerus", "lclavicle", (1, 0, 0), 5.0, (180, -30, -90), "rx ry rz"),
    ("lradius", "lhumerus", (1, 0, 0), 3.5, (180, -30, -90), "rx"),
    ("lwrist", "lradius", (1, 0, 0), 1.7, (0, 90, 90), "ry"),
    ("lhand", "lwrist", (1, 0, 0), 0.7, (0, 90, 90), "rx rz"),
    ("lfingers", "lhand", (1, 0, 0), 0.57, (0, 90, 90), "rx"),
    ("lthumb", "lwrist", (0.707107, 0, 0.707107), 0.8, (-90, 45, 0), "rx rz"),
]
_SPINE = [
    ("lowerback", "root", (0.01, 0.995, -0.09), 2.0, (0, 0, 0), "rx ry rz"),
    ("upperback", "lowerback", (0.03, 0.999, -0.02), 2.0, (0, 0, 0), "rx ry rz"),
    ("thorax", "upperback", (0.02, 0.999, 0.02), 2.0, (0, 0, 0), "rx ry rz"),
    ("lowerneck", "thorax", (-0.03, 0.99, 0.1), 1.7, (0, 0, 0), "rx ry rz"),
    ("upperneck", "lowerneck", (0.06, 0.99, -0.07), 1.7, (0, 0, 0), "rx ry rz"),
    ("head", "upperneck", (0.02, 0.999, -0.035), 1.7, (0, 0, 0), "rx ry rz"),
]


def _right(b):
    name, parent, d, length, axis, dofs = b
    rname = "r" + name[1:]
    rparent = parent if parent in ("root", "thorax") else "r" + parent[1:]
    return (rname, rparent, (-d[0], d[1], d[2]), length * 1.02, (axis[0], -axis[1], -axis[2]), dofs)


BONES = _LEFT[:5] + [_right(b) for b in _LEFT[:5]] + _SPINE + _LEFT[5:] + [_right(b) for b in _LEFT[5:]]


def asf_text() -> str:
    """The skeleton as ASF text (CRLF line endings, like the CMU originals)."""
    out = [":version 1.10", ":name VICON", ":units", "  mass 1.0", "  length 0.45", "  angle deg", ":root"]
    out += ["   order TX TY TZ RX RY RZ", "   axis XYZ", "   position 0 0 0", "   orientation 0 0 0", ":bonedata"]
    for k, (name, _, d, length, axis, dofs) in enumerate(BONES, 1):
        d = np.asarray(d, dtype=float) / np.linalg.norm(d)
        out += [
            "  begin",
            f"     id {k}",
            f"     name {name}",
            f"     direction {float(d[0])!r} {float(d[1])!r} {float(d[2])!r}",
        ]
        out += [f"     length {length!r}", f"     axis {axis[0]} {axis[1]} {axis[2]}  XYZ"]
        if dofs:
            out.append(f"    dof {dofs}")
        out.append("  end")
    children: dict[str, list[str]] = {}
    for name, parent, *_ in BONES:
        children.setdefault(parent, []).append(name)
    out += [":hierarchy", "  begin"] + [f"    {p} {' '.join(c)}" for p, c in children.items()] + ["  end"]
    return "\r\n".join(out) + "\r\n"


def amc_text(T: int = 20, seed: int = 0, amp_deg: float = 50.0) -> str:
    """T frames of random dof values (±amp_deg), a wandering root with unwrapped angles."""
    rng = np.random.default_rng(seed)
    lines = [":FULLY-SPECIFIED", ":DEGREES"]
    for t in range(T):
        lines.append(str(t + 1))
        root = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-700, 700, 3)])
        lines.append("root " + " ".join(f"{x:.6f}" for x in root))
        for name, _, _, _, _, dofs in BONES:
            if dofs:
                vals = rng.uniform(-amp_deg, amp_deg, len(dofs.split()))
                lines.append(name + " " + " ".join(f"{x:.6f}" for x in vals))
    return "\n".join(lines) + "\n"
