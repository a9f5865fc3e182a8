"""Motion of a rigid calibration board (thesis §3.6.1): rests, single-axis rotations, free falls.

A protocol is a list of moves; :func:`sample_moves` turns it into the board's kinematics on a sample grid.
Every move spans a whole number of samples; rotations turn about an axis fixed in the board frame with a
raised-cosine rate θ̇(τ) = Θ/T·(1 − cos 2πτ) (τ = time/T), whose samples sum to exactly Θ/dt, so the
rectangle-rule integral of noiseless gyro samples over a move is exact (the tests rely on it). A free fall
has world acceleration −g for ``fall_s`` and a raised-cosine upward pull by the cord for ``catch_s`` that
brings the board to rest again.

Protocols (:func:`board_protocol`, :func:`icosahedron_protocol`, :func:`test_protocol`) are built from a
seed; each move carries the protocol step it belongs to (``"turns"`` #1, ``"fall"`` #2, ``"positions"`` #3,
``"icosahedron"``, ``"test"``) so the simulator can write the true segmentation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot

GRAVITY = 9.81


@dataclass(frozen=True)
class Move:
    """One piece of board motion.

    kind: 'rest', 'rotate' or 'fall'; step: the protocol step it belongs to; seconds: duration (s);
    axis_board [3]: unit rotation axis in the board frame ('rotate'); angle: signed rotation angle (rad);
    fall_s: free-fall time, the rest of ``seconds`` is the catch ('fall').
    """

    kind: str
    step: str
    seconds: float
    axis_board: tuple[float, float, float] = (0.0, 0.0, 1.0)
    angle: float = 0.0
    fall_s: float = 0.0


@dataclass
class BoardKinematics:
    """The board's motion on the sample grid (T samples at rate_hz).

    q_world_from_board [T, 4] (ENU); omega_board [T, 3] rad/s in the board frame; acc_world [T, 3] m/s²
    (second derivative of position); moves: the Moves; spans [M, 2] int: first and one-past-last sample of
    each move.
    """

    q_world_from_board: np.ndarray
    omega_board: np.ndarray
    acc_world: np.ndarray
    moves: list[Move]
    spans: np.ndarray


def rest(step: str, seconds: float) -> Move:
    return Move("rest", step, seconds)


def rotate(step: str, seconds: float, rotvec_board: np.ndarray) -> Move:
    """A rotation by rotvec_board [3] (axis·angle, rad, board frame) over ``seconds``."""
    rotvec_board = np.asarray(rotvec_board, dtype=float)
    angle = float(np.linalg.norm(rotvec_board))
    axis = rotvec_board / angle if angle > 0 else np.array([0.0, 0.0, 1.0])
    return Move("rotate", step, seconds, tuple(axis), angle)


def fall(step: str, fall_s: float, catch_s: float) -> Move:
    return Move("fall", step, fall_s + catch_s, fall_s=fall_s)


def transition(step: str, seconds: float, q_from: np.ndarray, q_to: np.ndarray) -> Move:
    """Shortest single-axis rotation from board pose q_from to q_to ([4] q_world_from_board)."""
    return rotate(step, seconds, rot.as_rotvec(rot.mul(rot.conj(q_from), q_to)))


def sample_moves(moves: list[Move], q_start: np.ndarray, rate_hz: float) -> BoardKinematics:
    """The board's kinematics for a list of moves starting at pose q_start [4] (see the module docstring)."""
    counts = [max(1, int(round(m.seconds * rate_hz))) for m in moves]
    n = int(sum(counts))
    q = np.empty((n, 4))
    omega = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    spans = np.zeros((len(moves), 2), dtype=int)
    q_now = np.asarray(q_start, dtype=float)
    i = 0
    for k, (m, c) in enumerate(zip(moves, counts, strict=True)):
        tau = np.arange(c) / c
        if m.kind == "rotate":
            axis = np.asarray(m.axis_board)
            theta = m.angle * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
            q[i : i + c] = rot.mul(q_now, rot.from_rotvec(theta[:, None] * axis))
            omega[i : i + c] = (m.angle * rate_hz / c * (1.0 - np.cos(2 * np.pi * tau)))[:, None] * axis
            q_now = rot.normalize(rot.mul(q_now, rot.from_rotvec(m.angle * axis)))
        else:
            q[i : i + c] = q_now
            if m.kind == "fall":
                n_fall = max(1, int(round(m.fall_s * rate_hz)))
                n_catch = c - n_fall
                acc[i : i + n_fall, 2] = -GRAVITY
                tau_c = np.arange(n_catch) / max(n_catch, 1)
                acc[i + n_fall : i + c, 2] = GRAVITY * n_fall / max(n_catch, 1) * (1.0 - np.cos(2 * np.pi * tau_c))
        spans[k] = (i, i + c)
        i += c
    return BoardKinematics(q, omega, acc, list(moves), spans)


def pose_with_up(axis_up_board: np.ndarray, heading_rad: float, tilt_rotvec: np.ndarray | None = None) -> np.ndarray:
    """Board pose [4] q_world_from_board with board direction axis_up_board [3] pointing up (ENU z), turned by
    heading_rad about up, then tilted by tilt_rotvec [3] (rad, world frame; a table that is not level)."""
    q = rot.from_two_vectors(np.asarray(axis_up_board, dtype=float), np.array([0.0, 0.0, 1.0]))
    q = rot.mul(rot.from_rotvec(np.array([0.0, 0.0, heading_rad])), q)
    if tilt_rotvec is not None:
        q = rot.mul(rot.from_rotvec(np.asarray(tilt_rotvec, dtype=float)), q)
    return rot.normalize(q)


#: The six faces of a box, in an order where each step is a 90° tip over an edge (then ±z last pair).
BOX_FACES = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, -1], [-1, 0, 0], [0, -1, 0]], dtype=float)


def icosahedron_face_normals() -> np.ndarray:
    """[20, 3] unit outward normals of a regular icosahedron's faces (the dodecahedron's vertices)."""
    p = (1 + np.sqrt(5)) / 2
    v = [[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
    for a in (-1, 1):
        for b in (-1, 1):
            v += [[0, a / p, b * p], [a / p, b * p, 0], [a * p, 0, b / p]]
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@dataclass(frozen=True)
class ProtocolConfig:
    """Durations and counts of the board protocol (defaults: ≈ 2.5 min in all).

    turn_faces: board faces (rows of BOX_FACES) rotated level (#1); turns: full turns per face;
    turn_s: seconds for those turns; turn_overshoot_deg: the user stops up to this far past the last full
    turn (uniform draw; 0 = exactly on it); table_tilt_deg: 1-σ tilt of the table per axis;
    falls: number of free falls (#2); fall_s: free-fall time (0.2–0.3 s in the thesis); catch_s: the
    cord's catch; positions: stable positions of #3 (≥ 6); rest_s: seconds at rest between moves;
    transition_s: seconds of a transition between positions.
    """

    turn_faces: int = 6
    turns: int = 2
    turn_s: float = 8.0
    turn_overshoot_deg: float = 40.0
    table_tilt_deg: float = 1.0
    falls: int = 5
    fall_s: float = 0.25
    catch_s: float = 0.6
    positions: int = 8
    rest_s: float = 2.0
    transition_s: float = 2.5

    @classmethod
    def quick(cls) -> ProtocolConfig:
        """A 74-s protocol with the least of each step (tests, demos): 3 faces with one turn, 2 falls, 7 positions."""
        return cls(turn_faces=3, turns=1, turn_s=5.0, falls=2, positions=7, rest_s=1.5)


def _spread_directions(n: int, rng: np.random.Generator) -> np.ndarray:
    """n unit vectors [n, 3] spread over the sphere (a random rotation of a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    v = np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], axis=1)
    return rot.rotate(rot.from_rotvec(rng.normal(0, 1.5, 3)), v)


def board_protocol(
    rng: np.random.Generator, cfg: ProtocolConfig, steps: tuple[str, ...] = ("turns", "fall", "positions")
):
    """The three protocols of §3.6.1 in order, each step only if named in ``steps``.

    Returns (moves, q_start [4]). #1: the board on each of turn_faces faces on a (slightly tilted) table,
    ``turns`` full turns about the table's normal plus an overshoot, alternating direction, with rests
    around them and 90° tips between faces; #2: ``falls`` free falls from rest; #3: ``positions`` stable
    positions spread over the sphere with single-axis transitions between them.
    """
    moves: list[Move] = []
    tilt = np.deg2rad(cfg.table_tilt_deg)
    q_start = pose_with_up(BOX_FACES[0], rng.uniform(-np.pi, np.pi))
    q_now = q_start
    if "turns" in steps:
        for f in range(cfg.turn_faces):
            q_face = pose_with_up(BOX_FACES[f % 6], rng.uniform(-np.pi, np.pi), rng.normal(0, tilt, 3) * [1, 1, 0])
            if f > 0 or not np.allclose(q_face, q_now):
                moves += [rest("turns", cfg.rest_s), transition("turns", cfg.transition_s, q_now, q_face)]
            moves.append(rest("turns", cfg.rest_s))
            normal_world = rot.rotate(q_face, BOX_FACES[f % 6])
            angle = (2 * np.pi * cfg.turns + np.deg2rad(rng.uniform(0, cfg.turn_overshoot_deg))) * (-1) ** f
            # The table's normal in the board frame: rotating about it keeps the board on the table.
            moves.append(rotate("turns", cfg.turn_s, angle * rot.rotate(rot.conj(q_face), normal_world)))
            q_now = rot.mul(q_face, rot.from_rotvec(angle * rot.rotate(rot.conj(q_face), normal_world)))
        moves.append(rest("turns", cfg.rest_s))
    if "fall" in steps:
        for _ in range(cfg.falls):
            moves += [rest("fall", cfg.rest_s), fall("fall", cfg.fall_s, cfg.catch_s)]
        moves.append(rest("fall", cfg.rest_s))
    if "positions" in steps:
        for d in _spread_directions(cfg.positions, rng):
            q_pos = pose_with_up(d, rng.uniform(-np.pi, np.pi))
            moves += [transition("positions", cfg.transition_s, q_now, q_pos), rest("positions", cfg.rest_s + 1.0)]
            q_now = q_pos
    return moves, q_start


def icosahedron_protocol(rng: np.random.Generator, rest_s: float = 3.0, transition_s: float = 2.5):
    """The icosahedron platform (Fig. 3.7): rests on its 20 faces in a nearest-neighbour order, single-axis
    transitions between them. Returns (moves, q_start [4])."""
    normals = icosahedron_face_normals()
    order = [0]
    while len(order) < len(normals):
        left = [i for i in range(len(normals)) if i not in order]
        order.append(max(left, key=lambda i: normals[i] @ normals[order[-1]]))
    poses = [pose_with_up(-normals[i], rng.uniform(-np.pi, np.pi)) for i in order]  # resting on face i
    moves = [rest("icosahedron", rest_s)]
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        moves += [transition("icosahedron", transition_s, a, b), rest("icosahedron", rest_s)]
    return moves, poses[0]


def test_protocol(rng: np.random.Generator, positions: int = 10, rest_s: float = 2.0, transition_s: float = 1.5):
    """An independent test set: rests at random orientations, fast single-axis rotations between them (up to
    ≈ 4 rad/s), one level turn and one free fall. Returns (moves, q_start [4])."""
    q_now = pose_with_up(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
    q_start = q_now
    moves = [rest("test", rest_s)]
    for _ in range(positions):
        q_next = rot.normalize(rng.normal(size=4))
        moves += [transition("test", transition_s * rng.uniform(0.6, 1.4), q_now, q_next), rest("test", rest_s)]
        q_now = q_next
    moves += [
        rotate("test", 3.0, 2 * np.pi * rot.rotate(rot.conj(q_now), np.array([0.0, 0.0, 1.0]))),
        rest("test", 1.0),
    ]
    moves += [fall("test", 0.25, 0.6), rest("test", rest_s)]
    return moves, q_start
