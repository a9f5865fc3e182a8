"""``imocap fusion run`` on a small recording file: output arrays, flags, and errors that say what to do."""

from __future__ import annotations

import numpy as np
from fusion_signals import synth, wobble

from imocap.cli.main import main
from imocap.core import rotations as rot
from imocap.core.recording import Recording


def _recording(tmp_path, sensors=2):
    ds = [synth(seconds=4.0, rate=100.0, rate_fn=wobble, seed=i) for i in range(sensors)]
    rec = Recording(
        t_ns=(np.arange(400) * 1e7).astype(np.int64),
        sensors=[f"s{i}" for i in range(sensors)],
        acc=np.stack([d["acc"] for d in ds], 1),
        gyr=np.stack([d["gyr"] for d in ds], 1),
        mag=np.stack([d["mag"] for d in ds], 1),
        rate_hz=100.0,
        q_world_from_sensor=np.stack([d["q"] for d in ds], 1),
    )
    return rec.save(tmp_path / "rec.npz"), rec


def test_fusion_run_writes_orientation_covariance_bias_and_flags(tmp_path):
    path, rec = _recording(tmp_path)
    out = tmp_path / "est.npz"
    for filt in ("ekf2", "ekf1"):
        assert main(["fusion", "run", "--input", str(path), "--output", str(out), "--filter", filt]) == 0
        with np.load(out) as e:
            assert e["q_world_from_sensor"].shape == (400, 2, 4) and e["cov"].shape == (400, 2, 3, 3)
            assert e["gyro_bias"].shape == (400, 2, 3) and e["flags"].shape == (400, 2)
            assert str(e["filter"]) == filt and list(e["sensors"]) == ["s0", "s1"]
            err = np.degrees(rot.angle_between(e["q_world_from_sensor"][200:], rec.q_world_from_sensor[200:]))
            assert np.all(np.isfinite(e["cov"])) and np.median(err) < 5.0


def test_fusion_run_reports_bad_arguments_with_exit_status_2(tmp_path, capsys):
    path, _ = _recording(tmp_path, sensors=1)
    assert main(["fusion", "run", "-i", str(path), "-o", str(tmp_path / "e.npz"), "-f", "kalman"]) == 2
    assert main(["fusion", "run", "-i", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "e.npz")]) == 2
    bad = tmp_path / "p.json"
    bad.write_text('{"no_such_parameter": 1}')
    assert main(["fusion", "run", "-i", str(path), "-o", str(tmp_path / "e.npz"), "--params", str(bad)]) == 2
    bad.write_text('{"acc_calib": "yes"}')
    assert main(["fusion", "run", "-i", str(path), "-o", str(tmp_path / "e.npz"), "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "ekf2 or ekf1" in err and "acc_calib must be true or false" in err


def test_fusion_run_reports_its_error_against_the_truth_and_the_result_plots(tmp_path, capsys):
    path, rec = _recording(tmp_path)
    out = tmp_path / "est.npz"
    assert main(["fusion", "run", "-i", str(path), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "error against the recording's truth" in text
    pooled = [ln for ln in text.splitlines() if ln.strip().startswith("all ")][0]
    total = float(pooled.split()[1].rstrip("°"))
    with np.load(out) as e:
        skip = (rec.t_ns - rec.t_ns[0]) >= 2e9
        err = rot.angle_between(e["q_world_from_sensor"][skip], rec.q_world_from_sensor[skip])
    assert abs(total - np.degrees(np.sqrt(np.mean(err**2)))) < 0.01  # the printed figure is the RMS of the file's
    png = tmp_path / "est.png"
    assert main(["plot", "estimate", str(out), "-o", str(png)]) == 0 and png.stat().st_size > 10_000
    assert main(["plot", "estimate", str(path), "-o", str(png)]) == 2  # a recording is not a fusion result
    assert "is not a fusion result" in capsys.readouterr().err
