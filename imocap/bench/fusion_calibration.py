"""Online calibration over a 30-minute synthetic session (thesis Table 4.2), with and without it.

Six body-worn sensors (imocap.core.sim, ICM-20602 + MMC3416 error models: drifting, temperature-
dependent biases), a session that alternates still I-poses with arm raises, squats and walking,
in a homogeneous field. The offline calibration knows the sensitivities S but not the biases
(``--offline scale-only``, the thesis' case: offline calibration gives S and an initial guess, the
online calibration finds the rest), or also the biases at switch-on (``--offline switch-on``: only
their drift is left). Compared:

- with online calibration: EKF#2 defaults (node-side gyro bias, accelerometer bias, magnetometer
  hard-iron offset);
- without: the same filter with the gyro-bias update and both online calibrations off.

Figures (maximum over sensors and time, after the first minute): gyro bias error |b̂ − b|∞ (rad/s);
accelerometer norm deviation | |a − b̂_a| / g − 1 | over the still I-pose samples (%); magnetometer
norm deviation | |m − b̂_m| / |B| − 1 | (%). Bias estimates are sampled once per second.

    imocap bench fusion-calibration [--minutes 30]
"""

from __future__ import annotations

import numpy as np

from imocap.bench.fusion_synthetic import switch_on_calibration
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.params import DEFAULT, Ekf2Params
from imocap.core.fusion.run import apply_calibration
from imocap.core.fusion.state import Ekf2State
from imocap.core.motion import session

RATE_HZ = 100.0
BLOCK = [("i_pose", 20.0), ("arm_raise", 40.0), ("i_pose", 15.0), ("squat", 30.0), ("i_pose", 15.0), ("walk", 60.0)]


def synthesize(minutes: float = 30.0, seed: int = 0):
    from imocap.core.sim import synthesize_recording

    block_s = sum(s for _, s in BLOCK)
    n = max(int(np.ceil(minutes * 60.0 / block_s)), 1)
    motion = session(BLOCK * n, rate_hz=60.0, seed=seed)
    rec = synthesize_recording(motion, minutes * 60.0, RATE_HZ, seed=seed, environment="homogeneous", joint_truth=False)
    # still samples: inside the I-pose segments (1 s margins)
    still = np.zeros(rec.n_samples, dtype=bool)
    t = 0.0
    for _ in range(n):
        for name, secs in BLOCK:
            if name == "i_pose":
                a, b = int((t + 1.0) * RATE_HZ), int((t + secs - 1.0) * RATE_HZ)
                still[a : min(b, rec.n_samples)] = True
            t += secs
    return rec, still


def _run(acc, gyr, mag, t_ns, rate, p: Ekf2Params, step: int):
    S = acc.shape[1]
    st = Ekf2State.initial(S, rate, p)
    bg, ba, bm = [], [], []
    for a in range(0, acc.shape[0], step):
        b = min(a + step, acc.shape[0])
        st, out = run_block(st, gyr[a:b], acc[a:b], mag[a:b], t_ns[a:b], p)
        bg.append(out["gyro_bias"])
        ba.append(np.repeat(st.ba[None], b - a, 0))
        bm.append(np.repeat(st.bm[None], b - a, 0))
    return np.concatenate(bg), np.concatenate(ba), np.concatenate(bm)


def scale_only_calibration(rec):
    """An offline calibration that knows the sensitivities S but none of the biases (zeros)."""
    from imocap.core.calibration.triad import SensorCalibration, TriadCalibration

    return {
        name: SensorCalibration(**{t: TriadCalibration(S=rec.extras[f"truth_S_{t}"][s]) for t in ("acc", "gyr", "mag")})
        for s, name in enumerate(rec.sensors)
    }


def evaluate(minutes: float = 30.0, seed: int = 0, offline: str = "scale-only", base: Ekf2Params = DEFAULT) -> dict:
    """offline: "scale-only" (true S, biases unknown: online calibration must find them) or
    "switch-on" (true S and the biases at t = 0: only their drift is left); base: EKF#2's parameters."""
    rec, still = synthesize(minutes, seed)
    cal = scale_only_calibration(rec) if offline == "scale-only" else switch_on_calibration(rec)
    acc, gyr, mag = apply_calibration(rec.acc, rec.gyr, rec.mag, rec.sensors, cal)
    S = len(rec.sensors)
    # true residual biases in calibrated units: S⁻¹ (b(t) − b(0))
    true = {}
    for tri in ("gyr", "acc", "mag"):
        b = rec.extras[f"truth_bias_{tri}"]
        Sm = rec.extras[f"truth_S_{tri}"]
        b0 = np.zeros_like(b[0]) if offline == "scale-only" else b[0]
        true[tri] = np.stack([np.linalg.solve(Sm[s], (b[:, s] - b0[s]).T).T for s in range(S)], axis=1)
    B = np.linalg.norm(rec.extras["truth_field_world"], axis=-1)  # [T, S] µT
    g = 9.81
    skip = int(60 * RATE_HZ)
    variants = {
        "with online calibration": base,
        "without": base.replace(qs_min_s=1e9, acc_calib=False, mag_calib=False),
    }
    out = {"minutes": minutes, "sensors": rec.sensors, "offline": offline}
    for name, p in variants.items():
        bg, ba, bm = _run(acc, gyr, mag, rec.t_ns, RATE_HZ, p, int(RATE_HZ))
        gyro_err = np.abs(bg - true["gyr"])[skip:]
        a_dev = np.abs(np.linalg.norm(acc - ba, axis=-1) / g - 1.0)[still][skip // 100 :]
        finite = np.isfinite(mag[..., 0])
        m_dev = np.abs(np.linalg.norm(mag - bm, axis=-1) / B - 1.0)[finite]
        out[name] = {
            "gyro_bias_err_max": float(np.max(gyro_err)),
            "gyro_bias_err_rms": float(np.sqrt(np.mean(gyro_err**2))),
            "acc_norm_dev_max_pct": 100 * float(np.max(a_dev)),
            "acc_norm_dev_rms_pct": 100 * float(np.sqrt(np.mean(a_dev**2))),
            "mag_norm_dev_max_pct": 100 * float(np.max(m_dev)),
            "mag_norm_dev_rms_pct": 100 * float(np.sqrt(np.mean(m_dev**2))),
        }
    out["true_drift_gyr_max"] = float(np.max(np.abs(true["gyr"])))
    out["true_acc_bias_max"] = float(np.max(np.abs(true["acc"])))
    out["true_mag_bias_max"] = float(np.max(np.abs(true["mag"])))
    return out


def to_markdown(r: dict) -> str:
    a, b = r["with online calibration"], r["without"]
    return "\n".join(
        [
            f"{r['minutes']:.0f}-minute session, 6 sensors, offline calibration: {r['offline']}; "
            "maximum (RMS) over sensors and time after the first minute:",
            "",
            "| quantity | with online calibration | without | thesis Table 4.2 (with / without) |",
            "|---|---|---|---|",
            f"| gyro bias error (rad/s) | {a['gyro_bias_err_max']:.1e} ({a['gyro_bias_err_rms']:.1e}) | "
            f"{b['gyro_bias_err_max']:.1e} ({b['gyro_bias_err_rms']:.1e}) | ±1e-4 / ~1e-2 |",
            f"| accelerometer norm deviation, still samples (%) | {a['acc_norm_dev_max_pct']:.2f} "
            f"({a['acc_norm_dev_rms_pct']:.2f}) | {b['acc_norm_dev_max_pct']:.2f} ({b['acc_norm_dev_rms_pct']:.2f}) "
            "| ±0.08 / ±2.3 |",
            f"| magnetometer norm deviation (%) | {a['mag_norm_dev_max_pct']:.2f} ({a['mag_norm_dev_rms_pct']:.2f}) | "
            f"{b['mag_norm_dev_max_pct']:.2f} ({b['mag_norm_dev_rms_pct']:.2f}) | ±0.1 / ±3.4 |",
            "",
            f"Largest true residual bias (left by the offline calibration): gyro {r['true_drift_gyr_max']:.1e} rad/s, "
            f"accelerometer {r['true_acc_bias_max']:.2f} m/s², magnetometer {r['true_mag_bias_max']:.1f} µT.",
        ]
    )


def main(minutes: float = 30.0, seed: int = 0, offline: str = "scale-only") -> dict:
    r = evaluate(minutes, seed, offline)
    print(to_markdown(r))
    return r
