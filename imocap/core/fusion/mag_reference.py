"""The magnetic reference field and the disturbance tests that gate the heading update.

The thesis initialises a reference ``m_n = [√(m_x² + m_y²), 0, m_z]`` (norm and inclination of the
field, pointing north) and then relies on eq. 4.19 alone, which has no absolute heading. We keep
an explicit earth-frame reference and gate the magnetometer with it:

- **Reference.** Norm ``n_ref`` (µT), dip ``dip_ref`` (rad, elevation of the field above the
  horizontal, negative in the northern hemisphere) and heading ``psi_ref`` (rad; 0 means the
  field's horizontal part defines north). Norm and dip are averaged over the first
  ``mag_init_s`` of valid field (dip from the accelerometer, which needs no orientation), then
  follow the undisturbed field slowly (``mag_ref_tau``): a slowly changing site is tracked, a
  disturbance is not.
- **Gate.** The field is rejected (heading from the gyroscope only) while its smoothed norm
  deviates from ``n_ref`` by more than ``mag_norm_gate`` or its dip — measured against the
  predicted up direction — by more than ``mag_dip_gate``. A distortion that changes neither is
  caught by the 4.19/4.21 tests of the adaptive covariance (their evidence e is computed here).
- **New reference.** A disturbance that lasts (walking into another room) would otherwise leave
  heading to the gyroscope forever. After ``mag_max_reject_s`` of rejection, a field that has been
  stable in norm and dip and consistent with the gyroscope for ``mag_new_field_s`` becomes the
  reference. Its heading ``psi_ref`` is set to the field's current heading, so the estimate does
  not jump: north stays where the gyroscope carried it. A hard-iron offset that turns with the
  sensor never looks stable, so it is never accepted this way.
- **Re-seat.** The first reference is averaged from the accelerometer's up; if the sensor moved in
  that second, its dip is off and the gate rejects the true field for good. Until the reference is
  confirmed (``mag_confirm_s`` of field accepted while the filter is converged: an acceptance
  measured against an unconverged up confirms nothing), a rejected field stable for
  ``mag_reseat_s`` while the filter is converged replaces its norm and dip; ``psi_ref`` stays
  (the field keeps defining north).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.adaptive_covariance import mag_density
from imocap.core.fusion.mag_update import angle_between_vectors, carry_and_blend, predict_field
from imocap.core.fusion.params import Ekf2Params


@dataclass
class MagObservation:
    """What the reference says about one field sample."""

    use: bool  # use the sample for the heading update
    density: float  # rad²·s, direction noise density of eq. 4.20/4.21 (inf when rejected)
    disturbed: bool  # rejected by the gate or covariance raised above twice its floor
    ref_reset: bool  # a new reference was accepted on this sample


@dataclass
class MagReference:
    """Per-sensor reference field, smoothed field directions and rejection bookkeeping."""

    ready: bool = False
    init_time: float = 0.0
    init_norm_sum: float = 0.0
    init_dip_sum: float = 0.0
    init_count: int = 0
    n_ref: float = 0.0
    dip_ref: float = 0.0
    psi_ref: float = 0.0
    smooth_ok: bool = False
    m_fast: np.ndarray = field(default_factory=lambda: np.zeros(3))
    m_slow: np.ndarray = field(default_factory=lambda: np.zeros(3))
    n_fast: float = 0.0
    incl_slow: float = 0.0
    reject_time: float = 0.0
    cand_norm: float = 0.0
    cand_dip: float = 0.0
    cand_time: float = 0.0
    confirm_time: float = 0.0  # s of field accepted while converged since the reference was set
    last_residual: float = 0.0  # rad, 4.19 test
    last_incl_change: float = 0.0  # rad, 4.21 test
    last_dip: float = 0.0  # rad

    def restart_smoothing(self) -> None:
        """Forget the smoothed directions (after a gap, invalid samples or a bias change)."""
        self.smooth_ok = False

    def carry(self, q_delta: np.ndarray) -> None:
        """No field this sample (absent for a moment): carry the smoothed fields by the gyroscope (eq. 4.19)."""
        if self.smooth_ok:
            for name in ("m_fast", "m_slow"):
                v = predict_field(getattr(self, name), q_delta)
                setattr(self, name, v / np.linalg.norm(v))

    def observe(
        self,
        mag_c: np.ndarray,
        acc_unit: np.ndarray | None,
        g_pred: np.ndarray,
        q_delta: np.ndarray,
        omega_norm: float,
        dt: float,
        p: Ekf2Params,
        converged: bool = True,
    ) -> MagObservation:
        """Test one bias-corrected field sample mag_c [3] µT.

        acc_unit: [3] unit accelerometer reading or None (used only to initialise the dip);
        g_pred: [3] unit predicted up direction in the sensor frame; q_delta: [4] the step's
        rotation; omega_norm: rad/s; dt: s; converged: the filter has converged (its up is trusted).
        """
        n = float(np.linalg.norm(mag_c))
        m_unit = mag_c / n
        # eq. 4.19 carried low-passes of the field direction (fast: the sample, slow: "previous field")
        if not self.smooth_ok:  # start from the sample as it was one step back: 4.19 carries it here
            back = rot.rotate(q_delta, m_unit)
            self.m_fast, self.m_slow, self.n_fast = back, back.copy(), n
            self.incl_slow = angle_between_vectors(g_pred, m_unit)
            self.smooth_ok = True
        a_fast = 1.0 - np.exp(-dt / p.mag_fast_tau)
        a_slow = 1.0 - np.exp(-dt / p.mag_slow_tau)
        self.m_fast = carry_and_blend(self.m_fast, q_delta, m_unit, a_fast)
        slow_pred = carry_and_blend(self.m_slow, q_delta, m_unit, 0.0)
        residual = angle_between_vectors(self.m_fast, slow_pred)  # 4.19: field vs. its prediction
        self.m_slow = carry_and_blend(self.m_slow, q_delta, self.m_fast, a_slow)
        self.n_fast += a_fast * (n - self.n_fast)
        incl = angle_between_vectors(g_pred, self.m_fast)  # 4.21: inclination w.r.t. predicted gravity
        incl_change = abs(incl - self.incl_slow)
        self.incl_slow += a_slow * (incl - self.incl_slow)
        dip = 0.5 * np.pi - incl
        self.last_residual, self.last_incl_change, self.last_dip = residual, incl_change, dip

        if not self.ready:  # initialisation: average norm and dip (dip from the accelerometer)
            src = acc_unit if acc_unit is not None else g_pred
            self.init_norm_sum += n
            self.init_dip_sum += float(np.arcsin(np.clip(np.dot(src, m_unit), -1.0, 1.0)))
            self.init_count += 1
            self.init_time += dt
            if self.init_time >= p.mag_init_s:
                self.n_ref = self.init_norm_sum / self.init_count
                self.dip_ref = self.init_dip_sum / self.init_count
                self.ready = True
            return MagObservation(True, p.mag_variance, False, False)

        density = float(mag_density(omega_norm, residual, incl_change, p))
        gated = abs(self.n_fast / self.n_ref - 1.0) > p.mag_norm_gate or abs(dip - self.dip_ref) > p.mag_dip_gate
        if not gated:
            self.reject_time = 0.0
            self.cand_time = 0.0
            if converged:  # accepted against an unconverged up says nothing of the reference
                self.confirm_time += dt
            if density <= 2.0 * p.mag_variance:  # clean: let the reference follow slowly
                a_ref = 1.0 - np.exp(-dt / p.mag_ref_tau)
                self.n_ref += a_ref * (self.n_fast - self.n_ref)
                self.dip_ref += a_ref * (dip - self.dip_ref)
            return MagObservation(True, density, density > 2.0 * p.mag_variance, False)

        # rejected: gyro-only heading; watch for a stable new field
        self.reject_time += dt
        stable = (
            self.cand_time > 0.0
            and abs(self.n_fast / self.cand_norm - 1.0) < 0.5 * p.mag_norm_gate
            and abs(dip - self.cand_dip) < 0.5 * p.mag_dip_gate
            and residual < p.mag_innov_threshold
        )
        if stable:
            self.cand_norm += a_slow * (self.n_fast - self.cand_norm)
            self.cand_dip += a_slow * (dip - self.cand_dip)
            self.cand_time += dt
        else:
            self.cand_norm, self.cand_dip, self.cand_time = self.n_fast, dip, dt
        new_field = self.reject_time >= p.mag_max_reject_s and self.cand_time >= p.mag_new_field_s
        # never confirmed: the initial norm/dip were wrong (averaged while the sensor moved, the
        # accelerometer's up is off): re-seat them on the stable field, keep ψ_ref (no heading reset)
        reseat = converged and self.confirm_time < p.mag_confirm_s and self.cand_time >= p.mag_reseat_s
        if new_field or reseat:
            self.n_ref, self.dip_ref = self.cand_norm, self.cand_dip
            self.reject_time = 0.0
            self.cand_time = 0.0
            return MagObservation(True, density, True, new_field)
        return MagObservation(False, float("inf"), True, False)
