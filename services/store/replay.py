"""Republish a recording on the bus with its original timing (or as fast as consumers take it).

Messages go out in log-time order (hub time), each on its recorded key through a lossless publisher
(blocking, cached), so a pipeline that is slower than the replay slows it rather than losing data.
``--as-subject`` moves a recording to another subject id (keys and the payloads' subject field).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from imocap.bus import keys
from imocap.bus.codec import DECODERS
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher
from imocap.bus.session import open_session
from imocap.core.store.mcap_file import is_complete, read_messages, scan

log = logging.getLogger("imocap.store")

MAX_GAP_S = 5.0  # a longer silence in the recording (a hub restart, two sessions) is shortened to this


class ReplayError(ValueError):
    """A recording that cannot be replayed as asked."""


def _messages(path: Path, keyexpr: str | None):
    import zenoh

    ke = zenoh.KeyExpr(keyexpr) if keyexpr else None

    def ok(topic: str) -> bool:  # bus keys only: not the derived foxglove/ channels
        return keys.message_for_key(topic) is not None and (ke is None or ke.intersects(zenoh.KeyExpr(topic)))

    if is_complete(path):
        for topic, m, _ in read_messages(path, topic_filter=ok):
            yield topic, m.log_time, m.data
        return
    log.warning("replay: %s is incomplete; replaying what reads", path)
    got = []
    scan(path, lambda ch, m: got.append((ch.topic, m.log_time, m.data)) if ok(ch.topic) else None)
    got.sort(key=lambda x: x[1])
    yield from got


def _move(topic: str, data: bytes, subject: str) -> tuple[str, bytes]:
    p = keys.parse(topic)
    if p is None or p.subject is None:
        return topic, data
    new_topic = topic.replace(f"{keys.MOCAP}/{p.subject}/", f"{keys.MOCAP}/{subject}/", 1)
    name = keys.message_for_key(topic)
    if name:
        msg = DECODERS[name][1].FromString(data)
        if hasattr(msg, "subject"):
            msg.subject = subject
            for batch in getattr(msg, "batches", ()):  # a bundle's batches name their subject too
                batch.subject = subject
            data = msg.SerializeToString()
    return new_topic, data


def replay_file(
    path: Path,
    bus: BusConfig,
    *,
    speed: float | None = 1.0,
    keyexpr: str | None = None,
    as_subject: str | None = None,
    linger_s: float = 2.0,
) -> int:
    """Publish the recording; ``speed`` None: as fast as possible. Returns the number of messages."""
    if as_subject:
        try:
            keys.validate_subject(as_subject)
        except keys.BadKey as e:
            raise ReplayError(str(e)) from None
    if keyexpr:
        import zenoh

        try:
            zenoh.KeyExpr(keyexpr)
        except Exception:  # noqa: BLE001
            raise ReplayError(f"--keys {keyexpr!r} is not a key expression (e.g. 'mocap/**/raw')") from None
    session = open_session(bus, who="replay")
    pubs: dict[str, object] = {}
    n = 0
    try:
        t_first = wall0 = None
        shift = 0.0
        prev = None
        for topic, lt, data in _messages(Path(path), keyexpr):
            if as_subject:
                topic, data = _move(topic, data, as_subject)
            if speed is not None:
                if t_first is None:
                    t_first, wall0 = lt, time.monotonic()
                if prev is not None and (lt - prev) / 1e9 > MAX_GAP_S:
                    shift += (lt - prev) / 1e9 - MAX_GAP_S
                    log.info(
                        "replay: a %.1f s silence in the recording is shortened to %g s", (lt - prev) / 1e9, MAX_GAP_S
                    )
                prev = lt if prev is None else max(prev, lt)
                due = wall0 + ((lt - t_first) / 1e9 - shift) / speed
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            pub = pubs.get(topic)
            if pub is None:
                pub = pubs[topic] = declare_lossless_publisher(session, topic)
            pub.put(data)
            n += 1
        if n == 0:
            raise ReplayError(f"{path}: no message{' matches ' + keyexpr if keyexpr else ''} in this recording")
        time.sleep(linger_s)  # heartbeats let subscribers recover the last messages from the caches
    finally:
        for p in pubs.values():
            try:
                p.undeclare()
            except Exception:  # noqa: BLE001
                pass
        session.close()
    return n
