"""Erasure and retention of recordings on disk: a person's files removed, files past a retention age removed.

A subject's recordings are the files of its folder ``<root>/<site>/<person>/`` (one subject per file: every
key of a file names that subject), so erasing a person is removing that folder — every session, every part,
a recovery's leftovers — with nothing to rewrite elsewhere. What was removed is returned (:class:`Removal`),
so that the caller can say it.

A **tombstone** (``<root>/.erased.json``) keeps, per erased key, the last publisher and sequence number that
was stored: a store restarted while the publishers still hold those messages in their caches would archive
them again otherwise (the start-up cache sweep). It names the subject's keys and publisher ids, no data.

A running store holds its folder (``.store.lock``); another process hands it an erasure or a pruning as a
request file (``<root>/.requests/<id>.json``), and the store writes its answer beside it (``<id>.done.json``)
(:func:`submit`, :func:`wait_done`, :func:`take_requests`, :func:`answer`). Whoever may write the store's folder
may erase: no bus key can.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from imocap.core.store.layout import OTHER, subject_dir
from imocap.core.store.mcap_file import SOURCES_RECORD, decode_sources, file_metadata, file_summary, is_complete, scan

TOMBSTONE = ".erased.json"
#: a subject id as docs/keys.md defines it: two names, so that no id can lead out of the recordings folder
SUBJECT = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}/[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}")
REQUESTS = ".requests"


@dataclass(frozen=True)
class RemovedFile:
    path: str  # relative to the recordings folder
    bytes: int
    messages: int  # stored messages (a truncated file: those that read)


@dataclass
class Removal:
    """What an erasure or a pruning removed."""

    what: str  # "erase demo/s01" or "prune older than 30 d"
    files: list[RemovedFile] = field(default_factory=list)
    sources: dict[str, tuple[str, int]] = field(default_factory=dict)  # per key: the last stored publisher/sn

    @property
    def bytes(self) -> int:
        return sum(f.bytes for f in self.files)

    @property
    def messages(self) -> int:
        return sum(f.messages for f in self.files)

    def as_dict(self) -> dict:
        return {"what": self.what, "files": [vars(f) for f in self.files], "bytes": self.bytes,
                "messages": self.messages}  # fmt: skip

    def lines(self) -> list[str]:
        """One line per file, then the total: what ``imocap store delete|prune`` prints."""
        out = [f"removed {f.path} ({f.messages} message(s), {f.bytes} bytes)" for f in self.files]
        out.append(f"{self.what}: {len(self.files)} file(s), {self.messages} message(s), {self.bytes} bytes removed")
        return out


def removal_from_dict(d: dict) -> Removal:
    return Removal(d["what"], [RemovedFile(**f) for f in d["files"]])


def erase_subject(root: Path, subject: str, extra_sources: dict[str, tuple[str, int]] | None = None) -> Removal:
    """Remove every file of ``subject`` (``site/person``) under ``root``, its folder, and its site's folder when
    that is left empty; record its keys' last publishers in the tombstone. ``extra_sources``: what a running
    store knows beyond its files (its open file's). No file of the subject: an empty Removal."""
    if subject == OTHER or not SUBJECT.fullmatch(subject):
        raise ValueError(
            f"erase: {subject!r} is not a subject id '<site>/<person>' (each a name of letters, digits, _ - .)"
        )
    folder = subject_dir(root, subject)
    removal = Removal(f"erase {subject}")
    if folder.is_dir():
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            removal.files.append(_remove(root, path, removal.sources))
        for d in sorted((p for p in folder.rglob("*") if p.is_dir()), reverse=True):
            d.rmdir()
        folder.rmdir()
        if not any(folder.parent.iterdir()):
            folder.parent.rmdir()
    removal.sources.update(extra_sources or {})
    if removal.sources:
        add_tombstone(root, removal.sources)
    return removal


def expired(root: Path, max_age_s: float, *, now: float | None = None, active: set[Path] = frozenset()) -> list[Path]:
    """Recordings under ``root`` last written more than ``max_age_s`` ago (file modification time), except the
    ``active`` files (open in a running store)."""
    limit = (time.time() if now is None else now) - max_age_s
    files = (p for p in root.glob("**/*.mcap") if p.is_file() and p not in active)
    return sorted(p for p in files if p.stat().st_mtime < limit)


def prune(root: Path, max_age_s: float, *, now: float | None = None, active: set[Path] = frozenset()) -> Removal:
    """Remove the recordings past the retention age (:func:`expired`) and the folders they leave empty."""
    removal = Removal(f"prune older than {max_age_s / 86400:g} d")
    for path in expired(root, max_age_s, now=now, active=active):
        removal.files.append(_remove(root, path, removal.sources))
        for parent in (path.parent, path.parent.parent):
            if parent != root and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
    return removal


def _remove(root: Path, path: Path, sources: dict[str, tuple[str, int]]) -> RemovedFile:
    """Delete one file; its message count and last publishers per key (an MCAP file) are read first."""
    size = path.stat().st_size
    messages = 0
    if path.suffix == ".mcap" or path.name.endswith(".mcap.recovering"):
        if is_complete(path):  # the summary and the closing metadata say it: no chunk is read
            messages = int(file_summary(path)["messages"])
            sources.update(decode_sources(file_metadata(path).get(SOURCES_RECORD, {})))
        else:
            res = scan(path)
            messages = res.message_count
            sources.update(res.sources)
    path.unlink()
    return RemovedFile(str(path.relative_to(root)), size, messages)


# --- the tombstone


def tombstones(root: Path) -> dict[str, tuple[str, int]]:
    """Per erased key, the last publisher and sequence number that was stored (empty when nothing was erased)."""
    try:
        data = json.loads((root / TOMBSTONE).read_text())
    except FileNotFoundError:
        return {}
    return {k: (str(v[0]), int(v[1])) for k, v in data.items()}


def add_tombstone(root: Path, sources: dict[str, tuple[str, int]]) -> None:
    merged = {**tombstones(root), **sources}
    _write_atomic(root / TOMBSTONE, {k: list(v) for k, v in sorted(merged.items())})


# --- requests to a running store


def carry_out(root: Path, request: dict, timeout_s: float = 10.0) -> Removal:
    """Do ``request`` on ``root``: at once when no store runs there (holding its lock meanwhile), else through
    the running store, waiting ``timeout_s`` for its answer. RuntimeError when it does not answer or refuses."""
    with _folder_lock(root) as free:
        if free:
            return perform(root, request)
    path = submit(root, request)
    reply = wait_done(path, timeout_s)
    if reply is None:
        raise RuntimeError(
            f"the store running on {root} did not answer within {timeout_s:g} s; the request stays in {path.parent} "
            "and is carried out when the store gets to it (check its status: imocap echo 'imocap/status/store/**')"
        )
    if "error" in reply:
        raise RuntimeError(f"the store running on {root} refused: {reply['error']}")
    return removal_from_dict(reply["removal"])


def perform(root: Path, request: dict, *, active: set[Path] = frozenset()) -> Removal:
    """Carry out ``request`` (``{"erase": subject}`` or ``{"prune_s": age}``) on the files; ValueError if it is
    neither."""
    if "erase" in request:
        return erase_subject(root, str(request["erase"]))
    if "prune_s" in request:
        return prune(root, float(request["prune_s"]), active=active)
    raise ValueError(f"unknown request {sorted(request)}; known: erase, prune_s")


@contextmanager
def _folder_lock(root: Path) -> Iterator[bool]:
    """Hold ``root``'s ``.store.lock`` (the one a running store holds) while the block runs: True; False when a
    store holds it."""
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".store.lock", "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def submit(root: Path, request: dict) -> Path:
    """Hand ``request`` (``{"erase": subject}`` or ``{"prune_s": age}``) to the store running on ``root``; the
    path of the request file (its answer: :func:`wait_done`)."""
    path = root / REQUESTS / f"{uuid.uuid4().hex}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_atomic(path, request)
    return path


def wait_done(request: Path, timeout_s: float) -> dict | None:
    """The store's answer to ``request`` (removed with it), or None when none came within ``timeout_s``."""
    done = request.with_suffix(".done.json")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done.exists():
            answer = json.loads(done.read_text())
            done.unlink(missing_ok=True)
            return answer
        time.sleep(0.05)
    return None


def take_requests(root: Path) -> Iterator[tuple[Path, dict]]:
    """The requests waiting in ``root`` (oldest first), each with its path (for :func:`answer`)."""
    folder = root / REQUESTS
    if not folder.is_dir():
        return
    waiting = [p for p in folder.glob("*.json") if not p.name.endswith(".done.json")]
    for path in sorted(waiting, key=lambda p: p.stat().st_mtime):
        try:
            yield path, json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue


def answer(request: Path, reply: dict) -> None:
    """Write the answer of ``request`` and remove the request."""
    _write_atomic(request.with_suffix(".done.json"), reply)
    request.unlink(missing_ok=True)


def _write_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)
