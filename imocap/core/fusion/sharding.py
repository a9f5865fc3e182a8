"""Splitting sensors between fusion service replicas: a stable hash of ``subject/sensor``.

Replica i of n (``--shard i/n``) handles exactly the sensors whose key hashes to i, so n replicas
together handle every sensor once, whatever order they start in and whichever process runs them
(the hash is blake2b of the UTF-8 key, not Python's salted ``hash``).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` → (i, n) with 0 ≤ i < n; raises ValueError saying what is wrong otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"shard '{text}' is not of the form i/n (e.g. 0/3)")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or not 0 <= i < n:
        raise ValueError(f"shard '{text}': need n ≥ 1 and 0 ≤ i < n")
    return i, n


#: The word that stands for "this replica's ordinal" in a shard setting, e.g. ``ordinal/3``.
ORDINAL = "ordinal"


def ordinal_of(hostname: str) -> int:
    """The replica number at the end of a host name: ``fusion-2`` → 2 (a Kubernetes StatefulSet names
    its pods ``<name>-<ordinal>``); ValueError saying so when the name does not end in ``-<digits>``."""
    m = re.fullmatch(r".*-(\d+)", hostname.strip())
    if not m:
        raise ValueError(f"host name {hostname!r} does not end in -<number> (a StatefulSet pod's name does)")
    return int(m.group(1))


def resolve_ordinal(text: str, hostname: str) -> str:
    """``"ordinal/n"`` → ``"<the host name's ordinal>/n"``; any other shard text unchanged."""
    head, sep, tail = text.strip().partition("/")
    if head.strip().lower() != ORDINAL:
        return text
    return f"{ordinal_of(hostname)}{sep}{tail}"


def shard_of(subject: str, sensor: str, n_shards: int) -> int:
    """The shard (0 … n_shards − 1) that owns ``subject/sensor``."""
    if n_shards < 1:
        raise ValueError("n_shards must be at least 1")
    digest = hashlib.blake2b(f"{subject}/{sensor}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") % n_shards


def owns(subject: str, sensor: str, shard: tuple[int, int]) -> bool:
    """True if replica ``shard = (i, n)`` handles ``subject/sensor``."""
    i, n = shard
    return shard_of(subject, sensor, n) == i


def split(keys: Iterable[tuple[str, str]], n_shards: int) -> list[list[tuple[str, str]]]:
    """Partition (subject, sensor) keys into n_shards lists, input order kept within each."""
    out: list[list[tuple[str, str]]] = [[] for _ in range(n_shards)]
    for subject, sensor in keys:
        out[shard_of(subject, sensor, n_shards)].append((subject, sensor))
    return out
