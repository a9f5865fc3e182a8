"""A history answer that did not end within the querier's timeout says so: ``query_history`` tells a whole
answer (the store's ``.../history/end`` reply) from one cut short or from no store at all, on a real router with
a queryable that answers the way the store does (or stops before its end)."""

from __future__ import annotations

import json
import threading

import pytest

from imocap.bus import keys
from services.store.history import query_history

pytestmark = pytest.mark.integration

SUBJECT = "clinic/p07"


def _answering(session, items: int, end: bool, stall_s: float = 0.0):
    """A queryable on the subject's history that replies ``items`` messages, waits ``stall_s``, then its end."""
    release = threading.Event()

    def answer(query):
        with query:
            for i in range(items):
                query.reply(f"{keys.history(SUBJECT)}/pose", b"x", attachment=f"{i} {i} mocap/{SUBJECT}/pose".encode())
            release.wait(stall_s)
            if end:
                query.reply(f"{keys.history(SUBJECT)}/end", json.dumps({"returned": items}))

    return session.declare_queryable(f"{keys.history(SUBJECT)}/**", answer), release


def test_a_whole_answer_is_complete_and_a_cut_or_missing_one_says_so(bus_session):
    assert query_history(bus_session, SUBJECT, timeout=1.0).errors == [
        f"history of {SUBJECT}: no store answered within 1 s (is 'imocap store serve' running?)"
    ]

    q, _ = _answering(bus_session, 3, end=True)
    rep = query_history(bus_session, SUBJECT, timeout=5.0)
    assert rep.complete and not rep.errors and len(rep.items) == 3
    q.undeclare()

    q, release = _answering(bus_session, 3, end=True, stall_s=5.0)  # the end comes after the querier's timeout
    rep = query_history(bus_session, SUBJECT, timeout=1.0)
    release.set()
    q.undeclare()
    assert not rep.complete and len(rep.items) == 3
    assert rep.errors == [
        f"history of {SUBJECT}: the answer was cut by the 1-s timeout after 3 message(s); ask with a longer "
        "timeout, or a narrower range (from/to, limit)"
    ]
