import time, numpy as np
from imocap.core.dataset.prune import nets_judge, valid_runs
z = np.load("data_build/full/train.npz"); d = {k: z[k] for k in ("joint_rotvec", "seq_start", "seq_len", "seq_source")}; judge = nets_judge()
t, c = time.time(), time.process_time()
for src in sorted(set(d["seq_source"])):
    n = bad = dropped = 0
    for a, L, s in zip(d["seq_start"], d["seq_len"], d["seq_source"]):
        if s != src: continue
        v = judge(d["joint_rotvec"][a:a + L]); n += L; bad += (~v).sum(); dropped += L - sum(b - a for a, b in valid_runs(v))
    print(f"{src}: {bad} invalid, {dropped} dropped of {n} frames ({100 * dropped / n:.2f} %)")
print(f"{time.time() - t:.0f} s wall, {time.process_time() - c:.0f} CPU-s")
