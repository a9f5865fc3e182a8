"""Regenerate the committed protobuf Python code from proto/imocap/*.proto.

    .venv/bin/python proto/generate.py            # writes imocap/bus/proto_gen/
    .venv/bin/python proto/generate.py --out DIR  # writes elsewhere (the freshness test compares)

Uses grpcio-tools' bundled protoc (dev extra), so the output depends only on the pinned
grpcio-tools version. Each .proto is self-contained (no imports), so the generated modules can
live flat in one folder: ``imocap/bus/proto_gen/<name>_pb2.py`` (+ ``.pyi`` stubs).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROTO_DIR = ROOT / "proto"
DEFAULT_OUT = ROOT / "imocap" / "bus" / "proto_gen"
INIT = '"""Generated protobuf code (proto/generate.py); do not edit by hand."""\n'


def proto_files() -> list[Path]:
    return sorted((PROTO_DIR / "imocap").glob("*.proto"))


def generate(out: Path) -> list[Path]:
    """Run protoc on every schema and write ``*_pb2.py``/``*_pb2.pyi`` flat into ``out``."""
    from grpc_tools import protoc

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        rel = [str(p.relative_to(PROTO_DIR)) for p in proto_files()]
        args = ["protoc", f"-I{PROTO_DIR}", f"--python_out={tmp}", f"--pyi_out={tmp}", *rel]
        rc = protoc.main(args)
        if rc != 0:
            raise SystemExit(f"proto/generate.py: protoc failed with status {rc}")
        written = []
        for f in sorted(Path(tmp, "imocap").glob("*_pb2.py*")):
            dest = out / f.name
            shutil.copyfile(f, dest)
            written.append(dest)
    (out / "__init__.py").write_text(INIT)
    written.append(out / "__init__.py")
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    for p in generate(args.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
