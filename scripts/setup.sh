#!/usr/bin/env bash
# Create .venv and install imocap with its dev extras from this repository's pyproject.toml, then load the
# compiled orientation filter once so that its machine code is cached (a cold compile takes ~35 s; doing it
# here keeps the first demo and test run from waiting on it). Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[dev]'
.venv/bin/python - <<'PY'
import time

import numpy as np

from imocap.bus.codec import warm_up_scan
from imocap.core.fusion.run import run_filter
from services.fusion.bank import warm_up

t0 = time.monotonic()
warm_up()  # the live service's packed step
warm_up_scan()  # the fusion service's compiled read of raw bundles
z = np.zeros((20, 3))
t_ns = np.arange(20, dtype=np.int64) * 10_000_000
# the offline filter (acc, gyr, mag) with hub times, as `imocap fusion run` and the tests call it, and without
# (samples 1/rate apart): each is its own compiled specialisation (~40 s of CPU each on a cold cache)
run_filter(z + [0.0, 0.0, 9.81], z, z + [20.0, 0.0, -40.0], 100.0, t_ns=t_ns)
run_filter(z + [0.0, 0.0, 9.81], z, z + [20.0, 0.0, -40.0], 100.0)
print(f"setup: orientation filter ready ({time.monotonic() - t0:.1f} s)")
PY
