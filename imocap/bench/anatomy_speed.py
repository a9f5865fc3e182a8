"""``imocap bench anatomy-speed``: how many subjects one core's anatomy stage carries at 60 Hz.

What the service does per subject, timed with the process CPU clock: six sensors' orientation messages
(10 samples each at ``input_hz``) pushed for each of ``subjects`` subjects, over ``seconds`` of hub time,
into the service's :class:`~imocap.core.anatomy.bank.SegmentTrackerBank` (calibration applied, drift
correction on, slerp onto the 60-Hz grid, σ from the covariance), and the ready frames of all subjects
pulled once per message round. ``tracker=True`` times the readable reference instead: one
:class:`SegmentTracker` per subject, pulled after each subject's messages (the service before the bank).
Bus decoding/encoding is not included (it is the
service's); the figure is the core's cost. Subjects per core =
1 / (CPU seconds per subject-second of data).
"""

from __future__ import annotations

import time

import numpy as np

from imocap.core.anatomy.bank import SegmentTrackerBank
from imocap.core.anatomy.calibration import calibrate_static
from imocap.core.anatomy.timeline import SegmentTracker
from imocap.core.body.sites import SENSOR_NAMES


def _stream(seconds: float, input_hz: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """t_ns [T], q [T, 6, 4]: the demo subject's true sensor orientations (I-pose, then motion)."""
    from imocap.core.sim import synthesize_recording

    rec = synthesize_recording("clinic_session", max(seconds, 14.0), input_hz, seed=seed, errors=False)
    n = int(round(seconds * input_hz))
    return rec.t_ns[:n], rec.q_world_from_sensor[:n]


def measure(
    subjects: int = 50, seconds: float = 20.0, input_hz: float = 100.0, batch: int = 10, tracker: bool = False
) -> dict:
    """CPU seconds for ``subjects`` subjects over ``seconds`` of data (the bank, or one tracker each
    with ``tracker``); returns figures as a dict."""
    t_ns, q = _stream(seconds, input_hz, seed=0)
    ipose = slice(int(1.0 * input_hz), int(3.0 * input_hz))
    cal = calibrate_static(q[ipose], SENSOR_NAMES, t_ns=t_ns[ipose])
    cov = np.tile(np.eye(3) * 1e-4, (batch, 1, 1))
    frames = 0
    if tracker:
        trackers = [SegmentTracker(cal) for _ in range(subjects)]
        c0 = time.process_time()
        for i in range(0, len(t_ns) - batch + 1, batch):
            for tr in trackers:
                for k, s in enumerate(SENSOR_NAMES):
                    tr.push(s, t_ns[i : i + batch], q[i : i + batch, k], cov)
                block = tr.pull()
                frames += 0 if block is None else block.n_frames
        cpu = time.process_time() - c0
    else:
        bank = SegmentTrackerBank(SENSOR_NAMES)
        for n in range(subjects):
            bank.add(n, cal)
        c0 = time.process_time()
        for i in range(0, len(t_ns) - batch + 1, batch):
            for n in range(subjects):
                for k, s in enumerate(SENSOR_NAMES):
                    bank.push(n, s, t_ns[i : i + batch], q[i : i + batch, k], cov)
            frames += sum(b.n_frames for b in bank.pull().values())
        cpu = time.process_time() - c0
    data_s = (t_ns[-1] - t_ns[0]) / 1e9
    per_subject_s = cpu / (subjects * data_s)
    return {
        "subjects": subjects,
        "data_s": data_s,
        "input_hz": input_hz,
        "cpu_s": cpu,
        "frames": frames,
        "us_per_frame": 1e6 * cpu / max(frames, 1),
        "subjects_per_core": 1.0 / per_subject_s,
    }


def main(
    subjects: int = 50, seconds: float = 20.0, input_hz: float = 100.0, repeat: int = 3, tracker: bool = False
) -> None:
    runs = [measure(subjects, seconds, input_hz, tracker=tracker) for _ in range(repeat)]
    spc = [r["subjects_per_core"] for r in runs]
    us = [r["us_per_frame"] for r in runs]
    print(
        f"anatomy core ({'one SegmentTracker per subject' if tracker else 'SegmentTrackerBank'}), "
        f"{subjects} subjects × {runs[0]['data_s']:.0f} s at {input_hz:g} Hz input → 60 Hz segments, "
        f"{repeat} runs:\n"
        f"  subjects per core at 60 Hz: {min(spc):.0f}–{max(spc):.0f}\n"
        f"  CPU per 60-Hz frame of one subject: {min(us):.0f}–{max(us):.0f} µs\n"
        f"  frames per run: {runs[0]['frames']} (expected ≈ {subjects * runs[0]['data_s'] * 60:.0f})"
    )
