"""Where recordings live: ``<dir>/<site>/<person>/<session>-<part>.mcap``, one session per subject visit.

A session starts when a subject's first message arrives (or the store starts) and is named by that
UTC time (``20261221T144453Z``); its files are numbered parts, rotated by size and duration. Keys
that name no subject (``imocap/status/**`` if archived) go under ``<dir>/_bus/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from imocap.core.store.mcap_file import file_metadata, file_summary, is_complete, scan

OTHER = "_bus"


def subject_dir(root: Path, subject: str) -> Path:
    """Folder of one subject's recordings (``<root>/<site>/<person>``, ``<root>/_bus`` for OTHER)."""
    return root / OTHER if subject == OTHER else root.joinpath(*subject.split("/"))


def file_path(root: Path, subject: str, session: str, part: int) -> Path:
    return subject_dir(root, subject) / f"{session}-{part:03d}.mcap"


def recordings(root: Path, *, include_active: bool = True, subject: str | None = None) -> list[Path]:
    """Every recording under ``root`` (or one subject's), in name order (= time order within a subject)."""
    base = subject_dir(root, subject) if subject else root
    if not base.is_dir():
        return []
    pattern = "*.mcap" if subject else "**/*.mcap"
    return sorted(p for p in base.glob(pattern) if p.is_file())


def last_sources(root: Path) -> dict[str, tuple[str, int]]:
    """Every topic's last publisher and sequence number on disk: from each subject's newest file."""
    newest: dict[Path, Path] = {}
    for p in recordings(root):
        newest[p.parent] = p  # sorted: the last one wins
    out: dict[str, tuple[str, int]] = {}
    for p in newest.values():
        try:
            out.update(scan(p).sources if not is_complete(p) else _sources_of(p))
        except OSError:
            continue
    return out


def _sources_of(path: Path) -> dict[str, tuple[str, int]]:
    from imocap.core.store.mcap_file import SOURCES_RECORD, decode_sources

    md = file_metadata(path).get(SOURCES_RECORD)
    return decode_sources(md) if md else {}


@dataclass(frozen=True)
class SessionFile:
    """One file of a session, as listed by the history queryable."""

    path: Path
    session: str
    part: int
    start_ns: int
    end_ns: int
    messages: int
    bytes: int
    complete: bool
    topics: tuple[str, ...]

    def as_dict(self, root: Path) -> dict:
        return {
            "file": str(self.path.relative_to(root)) if self.path.is_relative_to(root) else str(self.path),
            "session": self.session,
            "part": self.part,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "messages": self.messages,
            "bytes": self.bytes,
            "complete": self.complete,
            "topics": list(self.topics),
        }


def describe(path: Path) -> SessionFile:
    """The SessionFile of one recording (an incomplete one counts only what its summary would say: 0)."""
    session, _, part = path.stem.rpartition("-")
    s = file_summary(path)
    return SessionFile(
        path=path,
        session=session,
        part=int(part) if part.isdigit() else 0,
        start_ns=int(s["start_ns"]),
        end_ns=int(s["end_ns"]),
        messages=int(s["messages"]),
        bytes=path.stat().st_size,
        complete=bool(s["messages"]) or is_complete(path),
        topics=tuple(s["topics"]),
    )
