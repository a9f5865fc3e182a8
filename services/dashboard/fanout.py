"""Messages to browsers without ever waiting for one: a bounded queue per browser, the oldest dropped.

The bus side (Zenoh callback threads) hands each message, already encoded as JSON text, to :meth:`Fanout.publish`,
which only schedules a call on the server's event loop and returns. There each :class:`ClientQueue` takes it; a
browser that reads slower than messages come loses the oldest ones (counted in ``dropped``), and nothing of that
reaches the bus or the other browsers.
"""

from __future__ import annotations

import asyncio
from collections import deque


class ClientQueue:
    """One browser's outgoing messages. subject: the subject whose live stream it wants ('' = none)."""

    def __init__(self, maxlen: int) -> None:
        self.items: deque[str] = deque(maxlen=maxlen)
        self.ready = asyncio.Event()
        self.subject = ""
        self.joints: tuple[str, ...] = ()
        self.sent = 0
        self.dropped = 0
        self.cursor: int | None = None  # poses of its subject already turned into angles (None: send backlog)

    def put(self, text: str) -> None:
        if len(self.items) == self.items.maxlen:
            self.dropped += 1
        self.items.append(text)
        self.ready.set()

    async def take(self) -> list[str]:
        """Everything queued, waiting until there is something."""
        await self.ready.wait()
        self.ready.clear()
        out = list(self.items)
        self.items.clear()
        self.sent += len(out)
        return out


class Fanout:
    """The set of connected browsers, fed from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop, queue_len: int) -> None:
        self.loop = loop
        self.queue_len = queue_len
        self.clients: set[ClientQueue] = set()

    def add(self) -> ClientQueue:
        c = ClientQueue(self.queue_len)
        self.clients.add(c)
        return c

    def remove(self, c: ClientQueue) -> None:
        self.clients.discard(c)

    def publish(self, text: str, subject: str | None = None) -> None:
        """Thread-safe, non-blocking: queue ``text`` for every browser (or those watching ``subject``)."""
        try:
            self.loop.call_soon_threadsafe(self._deliver, text, subject)
        except RuntimeError:  # the loop is closed: the server is stopping
            pass

    def _deliver(self, text: str, subject: str | None) -> None:
        for c in list(self.clients):
            if subject is None or c.subject == subject:
                c.put(text)

    @property
    def dropped(self) -> int:
        return sum(c.dropped for c in self.clients)
