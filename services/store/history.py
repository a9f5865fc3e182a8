"""The history queryable ``mocap/<site>/<person>/history``: stored messages of a subject, in time order.

Selector parameters (zenoh separates them with ``;``):

    from=<t_ns>     log time (hub time) ≥ this; default: the beginning
    to=<t_ns>       log time < this; default: the end
    keys=<keyexpr>  only topics matching this key expression (e.g. mocap/demo/s01/pose, mocap/**/raw)
    limit=<n>       at most n messages (default and cap: the store's history_max_replies, 10 000)
    skip=<n>        skip the first n matching messages at log time ``from`` (paging, see below)
    sessions        instead: list the subject's recorded files (JSON)

Each message is one reply on ``mocap/<site>/<person>/history/<the key's rest>`` (e.g.
``.../history/imu/left_wrist/raw``) with the stored payload as it was published and the attachment
``"<log_time> <publish_time> <original key>"``. When more messages match than ``limit``, a last reply on
``.../history/more`` says ``{"next_from": t, "skip": k, "returned": n}``: ask again with those to go on.
Every answer ends with a reply on ``.../history/end`` (``{"returned": n}``), so that a client can tell a whole
answer from one cut by its timeout. The listing is one reply on ``.../history/sessions``.

Ask with ``consolidation=NONE`` (replies on one key would otherwise be merged into one) on
``.../history/**``; :func:`query_history` does that.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass

from imocap.bus import keys
from imocap.core.store import layout
from imocap.core.store.mcap_file import is_complete, read_messages, scan

log = logging.getLogger("imocap.store")


class HistoryError(ValueError):
    """A history query that cannot be answered; the message says what to change."""


@dataclass(frozen=True)
class HistoryItem:
    topic: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class HistoryRequest:
    from_ns: int | None = None
    to_ns: int | None = None
    keys: str | None = None
    limit: int = 10_000
    skip: int = 0
    sessions: bool = False


def parse_request(params, max_replies: int) -> HistoryRequest:
    """HistoryRequest from a query's parameters (a zenoh Parameters or a mapping); HistoryError if malformed."""
    get = params.get

    def whole(name: str, default):
        v = get(name)
        if v is None or v == "":
            return default
        try:
            return int(v)
        except ValueError:
            raise HistoryError(f"history: {name}={v!r} must be a whole number of ns (hub time)") from None

    limit = whole("limit", max_replies)
    if limit < 1:
        raise HistoryError(f"history: limit={limit} must be ≥ 1")
    ke = get("keys") or None
    if ke:
        import zenoh

        try:
            zenoh.KeyExpr(ke)
        except Exception:  # noqa: BLE001
            raise HistoryError(f"history: keys={ke!r} is not a key expression (e.g. mocap/demo/s01/pose)") from None
    return HistoryRequest(
        from_ns=whole("from", None),
        to_ns=whole("to", None),
        keys=ke,
        limit=min(limit, max_replies),
        skip=max(0, whole("skip", 0)),
        sessions="sessions" in params,
    )


def collect(store, subject: str, req: HistoryRequest) -> tuple[list[HistoryItem], dict | None]:
    """The messages of ``subject`` that ``req`` asks for, in log-time order, and the ``more`` note (or None)."""
    topic_ok = _topic_filter(req.keys)
    lo = req.from_ns if req.from_ns is not None else 0
    hi = req.to_ns

    def wanted(t: int, topic: str) -> bool:
        return t >= lo and (hi is None or t < hi) and topic_ok(topic)

    active, size, channels = store.flush_subject(subject)
    items: list[HistoryItem] = []

    def on_message(ch, m) -> None:
        if wanted(m.log_time, ch.topic):
            items.append(HistoryItem(ch.topic, m.log_time, m.publish_time, m.data))

    def overlaps(start: int, end: int) -> bool:  # a chunk's log times against [lo, hi)
        return end >= lo and (hi is None or start < hi)

    for path in layout.recordings(store.cfg.dir, subject=subject):
        if path == active:  # the open file: its chunks out of range are skipped unread
            scan(path, on_message, limit_bytes=size, channels=channels, chunk_wanted=overlaps)
        elif not is_complete(path):
            scan(path, on_message)
        else:
            for topic, m, _ in read_messages(path, start_ns=lo, end_ns=hi, topic_filter=topic_ok):
                items.append(HistoryItem(topic, m.log_time, m.publish_time, m.data))
    for m in store.pending_of(subject):
        if wanted(m.log_time, m.topic):
            items.append(HistoryItem(m.topic, m.log_time, m.publish_time, m.data))
    items.sort(key=lambda x: x.log_time)  # stable: file order within one time
    if req.skip:
        n_at_start = 0
        while n_at_start < len(items) and n_at_start < req.skip and items[n_at_start].log_time == lo:
            n_at_start += 1
        items = items[n_at_start:]
    more = None
    if len(items) > req.limit:
        nxt = items[req.limit].log_time
        returned = items[: req.limit]
        skip = sum(1 for x in returned if x.log_time == nxt) + (req.skip if nxt == lo else 0)
        more = {"next_from": nxt, "skip": skip, "returned": len(returned)}
        items = returned
    return items, more


def sessions(store, subject: str) -> list[dict]:
    root = store.cfg.dir
    active, _, _ = store.flush_subject(subject)
    out = []
    for path in layout.recordings(root, subject=subject):
        d = layout.describe(path).as_dict(root)
        d["active"] = path == active
        out.append(d)
    return out


def _topic_filter(keyexpr: str | None):
    """Topics a query wants: bus keys matching ``keyexpr`` (the derived foxglove/ channels never)."""
    if not keyexpr:
        return lambda topic: topic.startswith(keys.MOCAP + "/")
    import zenoh

    ke = zenoh.KeyExpr(keyexpr)
    cache: dict[str, bool] = {}

    def ok(topic: str) -> bool:
        v = cache.get(topic)
        if v is None:
            v = cache[topic] = topic.startswith(keys.MOCAP + "/") and ke.intersects(zenoh.KeyExpr(topic))
        return v

    return ok


def reply_key(subject: str, topic: str) -> str:
    """``mocap/<s>/history/<rest>`` for a stored topic ``mocap/<s>/<rest>``."""
    prefix = f"{keys.MOCAP}/{subject}/"
    rest = topic[len(prefix) :] if topic.startswith(prefix) else topic.replace("/", "_")
    return f"{keys.history(subject)}/{rest}"


class History:
    """The queryable's callback, bound to a running Store."""

    def __init__(self, store) -> None:
        self.store = store

    def on_query(self, query) -> None:
        import zenoh

        svc = self.store.svc
        qkey = str(query.key_expr)
        chunks = qkey.split("/")
        with query:
            try:
                if len(chunks) < 4 or chunks[0] != keys.MOCAP or chunks[3] not in ("history", "**"):
                    return
                subjects = self._subjects(chunks[1], chunks[2])
                req = parse_request(query.parameters, self.store.cfg.history_max_replies)
                for subject in subjects:
                    if req.sessions:
                        query.reply(f"{keys.history(subject)}/sessions", json.dumps(sessions(self.store, subject)))
                        continue
                    items, more = collect(self.store, subject, req)
                    qke = zenoh.KeyExpr(qkey)
                    for it in items:
                        rk = reply_key(subject, it.topic)
                        if not qke.intersects(zenoh.KeyExpr(rk)):
                            rk = qkey if "*" not in qkey else rk
                        query.reply(rk, it.data, attachment=f"{it.log_time} {it.publish_time} {it.topic}".encode())
                    if more is not None:
                        query.reply(f"{keys.history(subject)}/more", json.dumps(more))
                    query.reply(f"{keys.history(subject)}/end", json.dumps({"returned": len(items)}))
                    svc.counters.inc("history_queries")
                    svc.counters.inc("history_replies", len(items))
            except HistoryError as e:
                query.reply_err(str(e))
            except Exception as e:  # noqa: BLE001 - a failed query must not hurt the archive
                svc.error(f"store: history query {query.selector} failed ({type(e).__name__}: {e})")
                try:
                    query.reply_err(f"history: the store failed to answer ({type(e).__name__}: {e})")
                except Exception:  # noqa: BLE001
                    pass

    def _subjects(self, site: str, person: str) -> list[str]:
        if "*" not in site and "*" not in person:
            return [f"{site}/{person}"]
        root = self.store.cfg.dir
        found = set(self.store.subjects)
        if root.is_dir():
            found |= {f"{p.parent.name}/{p.name}" for p in root.glob("*/*") if p.is_dir() and p.parent.name[0] != "_"}
        return sorted(
            s for s in found if s != layout.OTHER and _match(site, s.split("/")[0]) and _match(person, s.split("/")[1])
        )


def _match(pattern: str, chunk: str) -> bool:
    return pattern in ("*", "**") or pattern == chunk


@dataclass
class HistoryReply:
    items: list[HistoryItem]
    more: dict | None
    sessions: list[dict] | None
    errors: list[str]
    complete: bool = False  # the store's answer ended (its end or sessions reply arrived) within the timeout


def query_history(
    session,
    subject: str,
    *,
    from_ns: int | None = None,
    to_ns: int | None = None,
    keyexpr: str | None = None,
    limit: int | None = None,
    skip: int = 0,
    list_sessions: bool = False,
    timeout: float = 10.0,
) -> HistoryReply:
    """Ask the store for ``subject``'s history (client side); replies in the order the store sent them.

    An answer that did not end within ``timeout`` (no store answered, or the answer was cut) says so in
    ``errors``, with the messages that did arrive in ``items``."""
    import zenoh

    params = []
    for name, v in (("from", from_ns), ("to", to_ns), ("keys", keyexpr), ("limit", limit)):
        if v is not None:
            params.append(f"{name}={v}")
    if skip:
        params.append(f"skip={skip}")
    if list_sessions:
        params.append("sessions")
    sel = f"{keys.history(subject)}/**" + (f"?{';'.join(params)}" if params else "")
    out = HistoryReply([], None, None, [])
    replies = session.get(
        sel,
        timeout=timeout,
        consolidation=zenoh.ConsolidationMode.NONE,
        target=zenoh.QueryTarget.ALL,
    )
    for r in replies:
        if r.ok is None:
            out.errors.append(r.err.payload.to_string())
            continue
        key = str(r.ok.key_expr)
        if key.endswith("/history/more"):
            out.more = json.loads(r.ok.payload.to_bytes())
        elif key.endswith("/history/end"):
            out.complete = True
        elif key.endswith("/history/sessions"):
            out.sessions = json.loads(r.ok.payload.to_bytes())
            out.complete = True
        else:
            att = r.ok.attachment.to_string() if r.ok.attachment is not None else "0 0 " + key
            lt, pt, topic = att.split(" ", 2)
            out.items.append(HistoryItem(topic, int(lt), int(pt), r.ok.payload.to_bytes()))
    if not out.complete:  # zenoh's own word for it is a bare "Timeout" error reply, or nothing at all
        out.errors = [e for e in out.errors if e != "Timeout"] or [_unfinished(subject, len(out.items), timeout)]
    return out


def _unfinished(subject: str, received: int, timeout: float) -> str:
    if received == 0:
        return f"history of {subject}: no store answered within {timeout:g} s (is 'imocap store serve' running?)"
    return (
        f"history of {subject}: the answer was cut by the {timeout:g}-s timeout after {received} message(s); "
        "ask with a longer timeout, or a narrower range (from/to, limit)"
    )
