"""Kinematic-constraint residuals of a rigid board (thesis eq. 3.6–3.10) inside the Gaussian NLL (3.11).

Every function takes the net's calibrated outputs x [N, B, T, 3] in the problem's reference unit
(rad/s for the gyro, g for the accelerometer, the field norm for the magnetometer), their aleatoric
variance var [N, B, T] (reference unit², isotropic per axis) and a sample mask [B, T] (bool), and
returns one NLL term (a 0-d tensor) or None when the batch holds no sample of its kind.

The NLL of a residual r of d components with per-component variance v is ``‖r‖²/v + d·log v`` (the
Gaussian's negative log-likelihood up to ½ and a constant); eq. 3.11 writes the d = 1 case. Where a
residual combines two outputs (eq. 3.10: m_t and the rotated m_{t−k}) its variance is their sum.
"""

from __future__ import annotations

import torch


def nll(r2: torch.Tensor, var: torch.Tensor, dims: int, mask: torch.Tensor) -> torch.Tensor | None:
    """Mean over mask of ‖r‖²/v + d log v. r2, var, mask broadcastable to one shape; None if mask is empty."""
    mask = mask.expand_as(r2)
    if not bool(mask.any()):
        return None
    term = r2 / var + dims * torch.log(var)
    return term[mask].mean()


def norm_consistency(x: torch.Tensor, var: torch.Tensor, mask: torch.Tensor) -> torch.Tensor | None:
    """Eq. 3.6 / 3.8: every sensor of the board reads the board's rate (acceleration) norm, so each norm
    should equal the mean norm over the sensors at that sample. mask [B, T]: dynamic samples."""
    norms = torch.linalg.vector_norm(x, dim=-1)
    r = norms - norms.mean(dim=0, keepdim=True)
    return nll(r * r, var, 1, mask[None])


def known_norm(x: torch.Tensor, var: torch.Tensor, mask: torch.Tensor, norm: float) -> torch.Tensor | None:
    """|x| = norm on masked samples: the accelerometer at rest reads g, the magnetometer the field norm."""
    r = torch.linalg.vector_norm(x, dim=-1) - norm
    return nll(r * r, var, 1, mask[None])


def known_zero(x: torch.Tensor, var: torch.Tensor, mask: torch.Tensor) -> torch.Tensor | None:
    """x = 0 on masked samples: the gyroscope at rest, the accelerometer in free fall (protocol #2)."""
    return nll((x * x).sum(-1), var, 3, mask[None])


def full_turn(x: torch.Tensor, var: torch.Tensor, weights: torch.Tensor, angle: float) -> torch.Tensor:
    """Eq. 3.5 as a loss: level turns about an axis fixed in the board turn every gyro by the same angle.

    x [N, C, L, 3] rad/s: the chunks of ONE turn span (consecutive, state reset per chunk); weights [C, L]
    (s): the integration weights of each sample (0 outside the span). ∫ω dt is a vector of norm ``angle``
    (the axis is fixed in the sensor frame); its variance is Σ w² var. Returns the NLL over the sensors.
    """
    integral = torch.einsum("ncli,cl->ni", x, weights)
    v = torch.einsum("ncl,cl->n", var, weights * weights)
    r = torch.linalg.vector_norm(integral, dim=-1) - angle
    return (r * r / v + torch.log(v)).mean()


def rotation_consistency(
    x: torch.Tensor, var: torch.Tensor, R_world: torch.Tensor, mask: torch.Tensor, lag: int
) -> torch.Tensor | None:
    """Eq. 3.10: the field is fixed in the world, so m_t = R_{t−k}^t m_{t−k} with R from the gyroscope.

    Written in the gyro-integrated world frame (same residual norm): r = R_t m_t − R_{t−k} m_{t−k}.
    R_world [N, B, T, 3, 3] world_from_sensor; mask [B, T] valid samples; lag k samples.
    """
    w = torch.einsum("nbtij,nbtj->nbti", R_world, x)
    r = w[:, :, lag:] - w[:, :, :-lag]
    v = var[:, :, lag:] + var[:, :, :-lag]
    both = mask[:, lag:] & mask[:, :-lag]
    return nll((r * r).sum(-1), v, 3, both[None])


def position_pairs(x: torch.Tensor, var: torch.Tensor, R_world: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Eq. 3.7: between two stable positions the gravity vector is fixed in the world, so the mean reading
    of the second equals the first's rotated by the gyro-integrated rotation (written in the world frame).

    x [N, 2P, L, 3] (g): the averaging windows, first every pair's first position, then every pair's second;
    var [N, 2P, L]; R_world [N, 2P, L, 3, 3]; valid [2P, L]. A window's mean has variance Σvar/L².
    """
    w = valid[None, :, :, None].to(x.dtype)
    count = w.sum(dim=2)
    g_world = (torch.einsum("nplij,nplj->npli", R_world, x) * w).sum(2) / count
    v = (var * w[..., 0]).sum(2) / count[..., 0] ** 2
    first, second = g_world.chunk(2, dim=1)
    r = second - first
    pair_var = sum(v.chunk(2, dim=1))
    return ((r * r).sum(-1) / pair_var + 3.0 * torch.log(pair_var)).mean()
