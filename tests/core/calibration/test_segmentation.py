"""Segmentation finds every rest, free fall and full turn of a simulated protocol (with datasheet noise)."""

from __future__ import annotations

import numpy as np

from imocap.core.calibration import board_motion as bm
from imocap.core.calibration.board_sim import _moves
from imocap.core.calibration.segmentation import runs


def test_every_rest_fall_and_turn_set_is_found(noisy_board):
    rec, seg = noisy_board
    move = rec.extras["truth_move"]
    true_rests, true_falls = runs(move == 0), runs(move == 2)
    cfg = bm.ProtocolConfig.quick()
    assert seg.counts() == {
        "rest": len(true_rests),
        "turns": cfg.turn_faces,
        "fall": cfg.falls,
        "transition": len(true_rests) - 1 - cfg.turn_faces - cfg.falls,
    }
    for r, (a, b) in zip(seg.of_kind("rest"), true_rests, strict=True):
        assert a <= r.use[0] < r.use[1] <= b  # averaged samples are truly at rest
    for f, (a, _b) in zip(seg.of_kind("fall"), true_falls, strict=True):
        assert a <= f.use[0] and f.use[1] <= a + round(cfg.fall_s * rec.rate_hz)  # inside the free fall itself


def test_full_turns_end_where_the_board_has_turned_2pi_k(noisy_board):
    """Each set has ``turns`` ends; at the last the board has turned 2π·k to within 0.01 rad (0.6°)."""
    rec, seg = noisy_board
    cfg = bm.ProtocolConfig.quick()
    moves, q0 = _moves("board", 11, cfg, ("turns", "fall", "positions"))
    spans = bm.sample_moves(moves, q0, rec.rate_hz).spans
    turn_moves = [(m, s) for m, s in zip(moves, spans, strict=True) if m.kind == "rotate" and abs(m.angle) > 2 * np.pi]
    for (m, (a, b)), found in zip(turn_moves, seg.of_kind("turns"), strict=True):
        assert len(found.turn_ends) == cfg.turns
        tau = (found.turn_ends[-1] - a) / (b - a)
        theta = abs(m.angle) * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
        assert abs(theta - 2 * np.pi * cfg.turns) < 0.01


def test_a_slower_magnetometer_still_finds_every_turn():
    """The magnetometer at 25 Hz of 100 Hz (NaN between its samples, as the body simulator writes)."""
    from imocap.core.calibration.board_sim import simulate_board
    from imocap.core.calibration.segmentation import segment

    cfg = bm.ProtocolConfig.quick()
    rec = simulate_board(2, seed=11, config=cfg, mag_rate_hz=25.0)
    seg = segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
    moves, q0 = _moves("board", 11, cfg, ("turns", "fall", "positions"))
    spans = bm.sample_moves(moves, q0, rec.rate_hz).spans
    turn_moves = [(m, s) for m, s in zip(moves, spans, strict=True) if m.kind == "rotate" and abs(m.angle) > 2 * np.pi]
    assert len(seg.of_kind("turns")) == len(turn_moves) == cfg.turn_faces
    for (m, (a, b)), found in zip(turn_moves, seg.of_kind("turns"), strict=True):
        tau = (found.turn_ends[-1] - a) / (b - a)
        theta = abs(m.angle) * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
        assert len(found.turn_ends) == cfg.turns and abs(theta - 2 * np.pi * cfg.turns) < 0.02
