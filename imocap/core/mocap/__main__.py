"""Maintenance commands of the mocap package (they need the shared data).

``python -m imocap.core.mocap catalog [--verify] [--root DIR]``: clips and minutes per split (the
table of docs/data.md); ``--verify`` loads every clip and checks its frame count.
``python -m imocap.core.mocap derive <mapping.json> ...``: re-derive a mapping file's stored rest
corrections from its reference skeleton and rewrite the file.
"""

from __future__ import annotations

import argparse

from imocap.core.mocap.catalog import catalog, split_minutes, summary_rows, verify
from imocap.core.mocap.datasets import SPLITS
from imocap.core.mocap.load import derive_file


def _catalog(args: argparse.Namespace) -> int:
    clips = catalog(args.root)
    print("| split | data set | subject | clips | minutes |\n|---|---|---|---|---|")
    for s, d, sub, n, m in summary_rows(clips):
        print(f"| {s} | {d} | {sub} | {n} | {m:.2f} |")
    mins = split_minutes(clips)
    for s in SPLITS:
        print(f"{s}: {sum(c.split == s for c in clips)} clips, {mins[s]:.2f} min")
    print(f"total: {len(clips)} clips, {sum(mins.values()):.2f} min")
    if args.verify:
        problems = verify(clips, args.root)
        print(
            "\n".join(problems) if problems else f"verified: all {len(clips)} clips load with the MANIFEST frame counts"
        )
        return 1 if problems else 0
    return 0


def _derive(args: argparse.Namespace) -> int:
    for f in args.mapping:
        print(f, derive_file(f))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m imocap.core.mocap", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("catalog", help="clips and minutes per split")
    c.add_argument("--root", help="mocap folder (default: <data dir>/mocap)")
    c.add_argument("--verify", action="store_true", help="load every clip and check its frame count")
    c.set_defaults(func=_catalog)
    d = sub.add_parser("derive", help="re-derive the stored rest corrections of mapping files")
    d.add_argument("mapping", nargs="+", help="mapping JSON files")
    d.set_defaults(func=_derive)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
