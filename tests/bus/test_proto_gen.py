"""The committed generated code is exactly what proto/generate.py makes from proto/imocap/*.proto."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "imocap" / "bus" / "proto_gen"


def test_regenerating_the_protobuf_code_changes_nothing(tmp_path):
    subprocess.run(
        [sys.executable, str(ROOT / "proto" / "generate.py"), "--out", str(tmp_path)], check=True, capture_output=True
    )
    fresh = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    committed = {p.name: p.read_bytes() for p in COMMITTED.iterdir() if p.is_file()}
    assert sorted(fresh) == sorted(committed), "generated files differ: run .venv/bin/python proto/generate.py"
    changed = [name for name in fresh if fresh[name] != committed[name]]
    assert not changed, f"{changed} are stale: run .venv/bin/python proto/generate.py and commit"
