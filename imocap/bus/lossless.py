"""Publisher/subscriber pair for streams that must not lose a message (raw, everything archived).

Publisher: ``zenoh.ext`` advanced publisher with ``CongestionControl.BLOCK``, a cache of the last
``cache_samples`` messages, sample-miss detection with a heartbeat and publisher detection.
Subscriber: advanced subscriber with history (late joiners get the cache) and
``RecoveryConfig(heartbeat=True)``, which recovered every message across a router kill in
docs/bus-notes.md §3. Only the last ``cache_samples`` messages can be recovered; a miss beyond that is
reported to ``on_miss`` (and logged), never silently.

Argument types follow the binary, not the stubs (docs/bus-notes.md §3): heartbeat is a float in seconds.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

log = logging.getLogger("imocap.bus")

#: Messages kept per publisher for recovery: at ~100 messages/s per raw stream, about 100 s.
DEFAULT_CACHE = 10_000
HEARTBEAT_S = 0.5


def declare_lossless_publisher(
    session, key: str, *, cache_samples: int = DEFAULT_CACHE, heartbeat_s: float = HEARTBEAT_S
):
    """An AdvancedPublisher on ``key`` that blocks rather than drops and keeps a recovery cache."""
    import zenoh
    from zenoh.ext import CacheConfig, MissDetectionConfig, declare_advanced_publisher

    return declare_advanced_publisher(
        session,
        key,
        congestion_control=zenoh.CongestionControl.BLOCK,
        cache=CacheConfig(max_samples=int(cache_samples)),
        sample_miss_detection=MissDetectionConfig(heartbeat=float(heartbeat_s)),
        publisher_detection=True,
    )


def declare_lossless_subscriber(
    session,
    keyexpr: str,
    on_sample: Callable,
    *,
    history_samples: int = DEFAULT_CACHE,
    on_miss: Callable | None = None,
):
    """An AdvancedSubscriber on ``keyexpr`` calling ``on_sample(sample)``; history from late-joined
    or earlier publishers, heartbeat recovery, and ``on_miss(miss)`` for what could not be recovered
    (``miss.nb`` messages from ``miss.source``). Returns ``(subscriber, miss_listener)``."""
    from zenoh.ext import HistoryConfig, RecoveryConfig, declare_advanced_subscriber

    sub = declare_advanced_subscriber(
        session,
        keyexpr,
        on_sample,
        history=HistoryConfig(detect_late_publishers=True, max_samples=int(history_samples)),
        recovery=RecoveryConfig(heartbeat=True),
        subscriber_detection=True,
    )

    def _miss(miss) -> None:
        log.warning("bus: %d message(s) on %s could not be recovered (source %s)", miss.nb, keyexpr, miss.source)
        if on_miss is not None:
            on_miss(miss)

    listener = sub.sample_miss_listener(_miss)
    return sub, listener
