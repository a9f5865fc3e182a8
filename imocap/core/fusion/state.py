"""State of EKF#2 for S sensors: every per-sensor quantity as an array with leading dimension S.

The state is what changes every sample, kept apart from the parameters so that it can be
saved (``to_dict``), restored (``from_dict``), split between service replicas (``select``) and
joined again (``concat``). The compiled filter (ekf2.py) works on a packed copy, ``X [S, n_rows]``,
one row per sensor holding all its scalars (one sensor's state is ~1.5 kB, a few cache lines);
:meth:`Ekf2State.pack` and :meth:`Ekf2State.unpack` convert.

``FIELDS`` lists every field: name, per-sensor shape, meaning. The first block is the filter
proper; the others belong to the node-side bias estimator (gyro_bias.py), the quasi-static
detector (quasi_static.py), online calibration (online_calibration.py) and the magnetic
reference (mag_reference.py), with the same names there.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.flags import Flag
from imocap.core.fusion.params import DEFAULT, Ekf2Params

#: (name, per-sensor shape, meaning). Booleans are stored as 0.0 / 1.0.
FIELDS: tuple[tuple[str, tuple[int, ...], str], ...] = (
    ("q", (4,), "q_world_from_sensor, ENU, [w, x, y, z]"),
    ("P", (3, 3), "rad², world-frame orientation error covariance"),
    ("gyr_prev", (3,), "rad/s, last valid gyroscope sample (eq. 4.8 average, hold on invalid input)"),
    ("has_gyr_prev", (), "bool"),
    ("has_t_prev", (), "bool, t_prev_ns holds a time"),
    ("converged", (), "bool, initial convergence done (eq. 4.13 in use)"),
    ("conv_za", (2,), "rad, low-passed tilt residual while converging"),
    ("conv_zm", (), "rad, low-passed heading residual while converging"),
    ("conv_age", (), "s, converging this long"),
    ("mag_seen", (), "bool, a valid field sample has been seen"),
    ("mag_absent", (), "s since the last valid field sample (NaN marks an absent one)"),
    ("dt_nom", (), "s, nominal sample period"),
    ("g_ref", (), "m/s², gravity magnitude as this accelerometer reads it (thesis' g_avg), from quasi-static spans"),
    ("acc_lp", (3,), "m/s², gyro-carried low-pass of the specific force, sensor frame (acc_update.py)"),
    ("acc_lp_ok", (), "bool"),
    ("acc_e_lp", (), "rad, low-passed innovation magnitude of the raw specific force (eq. 4.13 evidence)"),
    ("ml_lag", (), "s, magnetometer lag behind the gyroscope (mag_latency.py)"),
    ("ml_num", (), "µT²·rad/s, lag estimator: Σ e·u"),
    ("ml_den", (), "(µT·rad/s)², lag estimator: Σ |u|²"),
    ("ml_anchor_m", (3,), "µT, bias-corrected field at the anchor (before lag compensation)"),
    ("ml_anchor_w", (3,), "rad/s, bias-corrected rate at the anchor"),
    ("ml_anchor_q", (4,), "sensor rotation since the anchor, q_anchor_from_now"),
    ("ml_anchor_t", (), "s since the anchor"),
    ("ml_ok", (), "bool, anchor set"),
    ("qs_gyr_mean", (3,), "rad/s, detector low-pass of the gyroscope"),
    ("qs_acc_mean", (3,), "m/s², detector low-pass of the accelerometer"),
    ("qs_gyr_dev2", (), "(rad/s)², low-passed squared gyro deviation"),
    ("qs_acc_dev2", (), "(m/s²)², low-passed squared acc deviation"),
    ("qs_steady", (), "s, time steady"),
    ("qs_started", (), "bool"),
    ("bg", (3,), "rad/s, gyroscope bias"),
    ("bg_P", (3, 3), "(rad/s)², bias covariance"),
    ("bg_active", (), "bool, inside a quasi-static interval"),
    ("bg_T", (), "s, interval length"),
    ("bg_since", (), "s, since the interval was last solved"),
    ("bg_int", (3,), "rad, ∫ω dt over the interval"),
    ("bg_b0", (3,), "rad/s, bias at the interval's start (prior)"),
    ("bg_P0", (3, 3), "(rad/s)², its covariance"),
    ("bg_g_lp", (3,), "unit up direction, low-passed"),
    ("bg_m_lp", (3,), "unit field direction, low-passed"),
    ("bg_m_norm_lp", (), "µT, low-passed field norm"),
    ("bg_lp_started", (), "bool"),
    ("bg_m_ok", (), "bool, field low-pass valid"),
    ("bg_g0", (3,), "unit up direction at the interval's start"),
    ("bg_m0", (3,), "unit field direction at the interval's start"),
    ("bg_m_norm0", (), "µT, field norm at the interval's start (0: no field)"),
    ("bg_dev2", (), "(rad/s)², largest low-passed gyro deviation in the interval (sway evidence)"),
    ("bg_prev", (3,), "rad/s, bias before the interval's last re-solve (restored if motion follows it closely)"),
    ("bg_P_prev", (3, 3), "(rad/s)², its covariance"),
    ("bg_since_solve", (), "s since the interval's last re-solve (1e9: none yet)"),
    ("ba", (3,), "m/s², accelerometer bias (online calibration)"),
    ("ba_A", (3, 3), "(m/s²)⁻², normal matrix of the bias estimator"),
    ("ba_qs_time", (), "s, quasi-static time since the last Gauss–Newton step"),
    ("bm_est", (3,), "µT, magnetometer hard-iron estimate"),
    ("bm_A", (3, 3), "µT⁻², its normal matrix"),
    ("bm", (3,), "µT, applied hard-iron offset"),
    ("bm_outliers", (), "consecutive Gauss–Newton steps with Huber-clipped residuals"),
    ("bm_engaged", (), "bool, a hard-iron change was detected: the applied offset follows the estimate"),
    ("bm_anchor_m", (3,), "µT, field sample at the anchor"),
    ("bm_anchor_q", (4,), "sensor rotation since the anchor, q_anchor_from_now"),
    ("bm_anchor_time", (), "s, since the anchor"),
    ("bm_has_anchor", (), "bool"),
    ("mr_ready", (), "bool, reference initialised"),
    ("mr_init_time", (), "s"),
    ("mr_init_norm_sum", (), "µT"),
    ("mr_init_dip_sum", (), "rad"),
    ("mr_init_count", (), "samples"),
    ("mr_n_ref", (), "µT, reference norm"),
    ("mr_dip_ref", (), "rad, reference dip (field elevation, negative: pointing down)"),
    ("mr_psi_ref", (), "rad, reference heading (0: the field defines north)"),
    ("mr_smooth_ok", (), "bool, smoothed fields valid"),
    ("mr_m_fast", (3,), "unit field, gyro-carried fast low-pass (eq. 4.19 current field)"),
    ("mr_m_slow", (3,), "unit field, gyro-carried slow low-pass (eq. 4.19 previous field)"),
    ("mr_n_fast", (), "µT, low-passed norm"),
    ("mr_incl_slow", (), "rad, low-passed inclination (eq. 4.21)"),
    ("mr_reject_time", (), "s, field rejected this long"),
    ("mr_cand_norm", (), "µT, candidate new reference norm"),
    ("mr_cand_dip", (), "rad, candidate new reference dip"),
    ("mr_cand_time", (), "s, candidate stable this long"),
    ("mr_confirm_time", (), "s of field accepted while converged since the reference was set (mag_reference.py)"),
    ("win_k", (), "samples per correction (correction_rate_hz; 1: every sample)"),
    ("win_n", (), "samples in the open window"),
    ("win_dt", (), "s, length of the open window"),
    ("win_dq", (4,), "gyro rotation over the open window (bias-corrected), q_first_from_now"),
    ("win_g_int", (3,), "rad, ∫ raw ω dt over the open window"),
    ("win_w_int", (), "rad, ∫ |ω − b| dt over the open window"),
    ("win_acc", (3,), "m/s², Σ specific force turned into the window's first frame"),
    ("win_acc_n", (), "valid accelerometer samples in the open window"),
    ("win_mag", (3,), "µT, Σ field turned into the window's first frame"),
    ("win_mag_n", (), "valid field samples in the open window"),
    ("win_qvar", (), "rad², process variance over the open window (eq. 4.10 per sample, held and gap terms)"),
    ("win_flags", (), "state flags of the last correction (repeated on the window's samples)"),
)


def _layout() -> tuple[dict[str, int], int]:
    offsets, row = {}, 0
    for name, shape, _ in FIELDS:
        offsets[name] = row
        row += int(np.prod(shape)) if shape else 1
    return offsets, row


OFFSETS, N_ROWS = _layout()
SHAPES = {name: shape for name, shape, _ in FIELDS}
#: the same offsets as a named tuple, ``X[s, ROW.bg + 1]`` (what the compiled filter reads: constants to numba)
ROW = namedtuple("StateRow", list(OFFSETS))(**OFFSETS)


def window_samples(rate_hz: float | np.ndarray, params: Ekf2Params = DEFAULT) -> np.ndarray:
    """Samples per correction at rate_hz: round(rate / correction_rate_hz), at least 1 (EKF#1: 1)."""
    rate = np.asarray(rate_hz, dtype=float)
    if params.correction_rate_hz <= 0.0 or params.ekf1_mode:
        return np.ones_like(rate)
    return np.maximum(1.0, np.round(rate / params.correction_rate_hz))


@dataclass
class Ekf2State:
    """EKF#2 state of S sensors: ``data[name]`` is [S, *shape] (see FIELDS); t_prev_ns [S] int64."""

    data: dict[str, np.ndarray]
    t_prev_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_sensors(self) -> int:
        return int(self.data["q"].shape[0])

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    @classmethod
    def initial(
        cls,
        n_sensors: int,
        rate_hz: float | np.ndarray,
        params: Ekf2Params = DEFAULT,
        gyr_bias: np.ndarray | None = None,
    ) -> Ekf2State:
        """The state before the first sample: identity orientation, initial covariances, no reference.

        rate_hz: scalar or [S] Hz; gyr_bias: [S, 3] rad/s initial bias (zeros if None).
        """
        S = int(n_sensors)
        data = {name: np.zeros((S, *shape)) for name, shape, _ in FIELDS}
        data["q"][:] = rot.identity()
        data["P"][:] = np.eye(3) * params.init_sigma**2
        data["dt_nom"][:] = 1.0 / np.broadcast_to(np.asarray(rate_hz, dtype=float), (S,))
        data["g_ref"][:] = params.gravity
        data["ml_lag"][:] = params.mag_delay
        data["qs_gyr_dev2"][:] = 1.0
        data["qs_acc_dev2"][:] = 1.0
        if gyr_bias is not None:
            data["bg"][:] = np.broadcast_to(np.asarray(gyr_bias, dtype=float), (S, 3))
        data["bg_P"][:] = np.eye(3) * params.bias_sigma_init**2
        data["bg_P0"][:] = np.eye(3)
        data["ba_A"][:] = np.eye(3) / params.acc_bias_sigma**2
        data["bm_A"][:] = np.eye(3) / params.mag_bias_sigma**2
        data["bm_anchor_q"][:] = rot.identity()
        data["ml_anchor_q"][:] = rot.identity()
        data["bg_since_solve"][:] = 1e9
        data["win_k"][:] = window_samples(rate_hz, params)
        data["win_dq"][:] = rot.identity()
        data["win_flags"][:] = int(Flag.CONVERGING)  # until the first correction says otherwise
        return cls(data=data, t_prev_ns=np.zeros(S, dtype=np.int64))

    # --- packing for the compiled filter -------------------------------------------------------
    def pack(self) -> np.ndarray:
        """Packed copy X [S, N_ROWS]: one row per sensor, one column per scalar (see OFFSETS)."""
        S = self.n_sensors
        X = np.empty((S, N_ROWS))
        for name, shape, _ in FIELDS:
            k = int(np.prod(shape)) if shape else 1
            X[:, OFFSETS[name] : OFFSETS[name] + k] = self.data[name].reshape(S, k)
        return X

    @classmethod
    def unpack(cls, X: np.ndarray, t_prev_ns: np.ndarray) -> Ekf2State:
        """Inverse of :meth:`pack`."""
        S = X.shape[0]
        data = {}
        for name, shape, _ in FIELDS:
            k = int(np.prod(shape)) if shape else 1
            data[name] = X[:, OFFSETS[name] : OFFSETS[name] + k].copy().reshape(S, *shape)
        return cls(data=data, t_prev_ns=np.asarray(t_prev_ns, dtype=np.int64).copy())

    # --- save, restore, shard ------------------------------------------------------------------
    def to_dict(self) -> dict[str, np.ndarray]:
        """Plain dict of arrays (npz-able): every field plus ``t_prev_ns``."""
        d = {name: v.copy() for name, v in self.data.items()}
        d["t_prev_ns"] = self.t_prev_ns.copy()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, np.ndarray]) -> Ekf2State:
        """Restore from :meth:`to_dict` output; raises ValueError naming a missing or misshaped field."""
        missing = [name for name, _, _ in FIELDS if name not in d] + (["t_prev_ns"] if "t_prev_ns" not in d else [])
        if missing:
            raise ValueError(f"fusion state: missing field(s) {missing}; was it written by Ekf2State.to_dict?")
        S = int(np.shape(d["q"])[0])
        data = {}
        for name, shape, _ in FIELDS:
            a = np.asarray(d[name], dtype=float)
            if a.shape != (S, *shape):
                raise ValueError(f"fusion state: field '{name}' has shape {a.shape}, expected {(S, *shape)}")
            data[name] = a.copy()
        return cls(data=data, t_prev_ns=np.asarray(d["t_prev_ns"], dtype=np.int64).reshape(S).copy())

    def select(self, index: np.ndarray | list[int]) -> Ekf2State:
        """The state of a subset of sensors (in the order of ``index``)."""
        idx = np.asarray(index, dtype=int)
        return Ekf2State(data={k: v[idx].copy() for k, v in self.data.items()}, t_prev_ns=self.t_prev_ns[idx].copy())

    @staticmethod
    def concat(states: list[Ekf2State]) -> Ekf2State:
        """Join states of disjoint sensor sets (sensor order: first state's sensors first)."""
        return Ekf2State(
            data={k: np.concatenate([s.data[k] for s in states]) for k in states[0].data},
            t_prev_ns=np.concatenate([s.t_prev_ns for s in states]),
        )
