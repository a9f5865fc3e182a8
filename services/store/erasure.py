"""Erasure and retention in a running store: the requests handed to it through its folder, and the pruning by age.

``imocap store delete --subject site/person`` and ``imocap store prune`` leave a request in the recordings
folder when a store holds it (imocap/core/store/erasure.py). The store's writer loop takes them every flush
(about 0.5 s): for an erasure it first drains what arrived, drops the subject's open file, the messages it holds
in memory and its bookkeeping, then removes its files; history queries have nothing of the person from then on.
With ``retention_days`` set it prunes closed recordings past that age once a minute.
"""

from __future__ import annotations

import logging
import time

from imocap.core.store import erasure
from imocap.core.store.erasure import Removal

log = logging.getLogger("imocap.store")

#: How often the retention age is checked, s.
PRUNE_PERIOD_S = 60.0


class StoreErasure:
    """The erasure and retention duties of one running :class:`~services.store.service.Store`."""

    def __init__(self, store) -> None:
        self.store = store
        self._next_prune = 0.0

    def tick(self, now: float) -> None:
        """Carry out waiting requests; prune when the retention period is due. Runs in the writer loop."""
        root = self.store.cfg.dir
        for path, request in erasure.take_requests(root):
            try:
                removal = self.erase(request["erase"]) if "erase" in request else self.prune(request)
                erasure.answer(path, {"removal": removal.as_dict()})
            except (ValueError, KeyError, OSError) as e:
                self.store.svc.error(f"store: request {path.name} refused: {e}")
                erasure.answer(path, {"error": str(e)})
        if self.store.cfg.retention_s > 0 and now >= self._next_prune:
            self._next_prune = now + PRUNE_PERIOD_S
            removal = self.prune({"prune_s": self.store.cfg.retention_s})
            if removal.files:
                log.info("store: retention: %s", removal.lines()[-1])

    def erase(self, subject: str) -> Removal:
        """Drop everything of ``subject`` this store holds, open or not, then remove its files."""
        st = self.store
        with st._lock:  # noqa: SLF001 - the writers' lock: the writer loop and history queries take it too
            st.drain()
            s = st.subjects.pop(subject, None)
            known: dict[str, tuple[str, int]] = {}
            if s is not None:
                known.update(s.sources)
                if s.writer is not None:
                    known.update(s.writer.persisted_sources)
                    known.update({m.topic: (m.source, m.sn) for m in s.writer.unflushed if m.source})
                    s.writer.abandon()
                known.update({m.topic: (m.source, m.sn) for m in s.pending if m.source})
                st._pending_total -= s.pending_bytes  # noqa: SLF001
            removal = erasure.erase_subject(st.cfg.dir, subject, known)
            st._restored.update(removal.sources)  # noqa: SLF001 - a swept duplicate is not archived again
        st.svc.counters.inc("subjects_erased")
        st.svc.counters.inc("files_erased", len(removal.files))
        log.info("store: %s", removal.lines()[-1])
        return removal

    def prune(self, request: dict) -> Removal:
        """Remove the closed recordings older than ``request["prune_s"]`` (the open files are kept)."""
        st = self.store
        with st._lock:  # noqa: SLF001
            active = {s.writer.path for s in st.subjects.values() if s.writer is not None}
            active |= {p for s in st.subjects.values() for p in s.broken}
            removal = erasure.prune(st.cfg.dir, float(request["prune_s"]), now=time.time(), active=active)
        st.svc.counters.inc("files_pruned", len(removal.files))
        return removal
