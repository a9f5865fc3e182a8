"""The calibration report's picture: every sensor's norm before and after, and the uncertainty band.

Rows: gyroscope, accelerometer, magnetometer. Left: raw norms of all sensors; middle: calibrated norms
(a rigid board: they should coincide, Fig. 3.10/3.12); right: the board-mean calibrated norm with the ±1σ band
of the first sensor, σ at rest where the board rests and in motion elsewhere (Fig. 3.21–3.23).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from imocap.core.calibration.evaluation import calibrated_outputs  # noqa: E402
from imocap.core.calibration.result import CalibrationResult  # noqa: E402
from imocap.core.calibration.segmentation import Segmentation  # noqa: E402
from imocap.core.calibration.uncertainty import rest_mask  # noqa: E402
from imocap.core.recording import Recording  # noqa: E402

_ROWS = (("gyr", "gyroscope |ω| (rad/s)"), ("acc", "accelerometer |a| (m/s²)"), ("mag", "magnetometer |m| (µT)"))


def plot_calibration_report(result: CalibrationResult, rec: Recording, seg: Segmentation, out: Path) -> Path:
    """Draw the report's PNG (see the module docstring) to out and return it."""
    cal = calibrated_outputs(result.sensors, rec)
    t = (rec.t_ns - rec.t_ns[0]) * 1e-9
    static = rest_mask(seg, rec.n_samples)
    fig, axes = plt.subplots(3, 3, figsize=(16, 10), sharex=True)
    for row, (triad, label) in enumerate(_ROWS):
        raw_n = np.linalg.norm(getattr(rec, triad), axis=-1)
        cal_n = np.linalg.norm(cal[triad], axis=-1)
        axes[row, 0].plot(t, raw_n, lw=0.6)
        axes[row, 1].plot(t, cal_n, lw=0.6)
        mean = np.nanmean(cal_n, axis=1)
        unc = result.uncertainty.get(rec.sensors[0], {}).get(triad)
        axes[row, 2].plot(t, mean, "k", lw=0.6, label="board mean")
        if unc:
            sigma = np.where(static, np.linalg.norm(unc["sigma_static"]), np.linalg.norm(unc["sigma_dynamic"]))
            axes[row, 2].fill_between(t, mean - sigma, mean + sigma, color="tab:orange", alpha=0.4, label="±1σ")
            axes[row, 2].legend(loc="upper right", fontsize=7)
        axes[row, 0].set_ylabel(label)
    for col, title in enumerate(("raw (all sensors)", f"calibrated ({result.method})", "uncertainty static / dynamic")):
        axes[0, col].set_title(title)
        axes[2, col].set_xlabel("time (s)")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
