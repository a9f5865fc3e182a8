"""Make the router's refusals visible: zenoh denies access silently and words TLS failures obscurely
(docs/bus-notes.md §6), so the router reads its own zenoh log back and turns every refusal into one clear line.

What zenoh 1.10.2 writes (measured; its log goes to stdout, fd 1), at TRACE of ``ACL_TARGET``:

- a real check: ``<zid> on Interface(lo)+CertCommonName(dash-A)+Transport(Tls)+<zid> is unauthorized to Put
  (ingress) on mocap/siteB/x``, or for a declared key expression ``Using cached result: <zid> is unauthorized ...``
  (the zenoh id only);
- ``ACL (ingress): caching permissions for `K` ...`` followed, on the same thread, by one "is (un)authorized"
  line per kind of message on K: an evaluation, not an attempt, so those are not reported;
- at INFO, ``<zid> did not match any configured ACL subject`` (a member no rule names: everything is denied).
- and one "is authorized" line for every permitted message in (``Using cached result: ...`` for a declared
  publisher) and one for each member it goes out to: 100 puts to one subscriber gave 201 lines. These are
  dropped as bytes (``_PERMITTED``); zenoh's formatting of them is what the refusal log costs.

A refused TLS handshake is a WARN of ``zenoh_link_tls`` ("invalid peer certificate: UnknownIssuer", "peer sent no
certificates", "received fatal alert: UnknownCA | DecryptError | CertificateRequired") with a misleading hint
about the open-file limit. :class:`RefusalLog` rewords those (each distinct refusal at its 1st, 2nd, 4th, ...
time), drops the access-control chatter and passes every other line through unchanged.
"""

from __future__ import annotations

import logging
import os
import re
import sys
import threading

ACL_TARGET = "zenoh::net::routing::interceptor::access_control"
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_CHECK = re.compile(
    r"(?P<cached>Using cached result: )?(?P<zid>[0-9a-f]+)(?P<attrs> on \S+)? is (?P<verdict>un)?authorized to "
    r"(?P<action>.+?) \((?P<flow>ingress|egress)\) on (?P<key>\S+)"
)
_CACHING = re.compile(r"ACL \((?P<flow>ingress|egress)\): caching permissions for `(?P<key>[^`]*)`")
_NO_SUBJECT = re.compile(r"(?P<zid>[0-9a-f]+) did not match any configured ACL subject")
_TLS = re.compile(
    r"zenoh_link_tls\S*: (?P<cause>(invalid peer certificate|peer sent no certificates|received fatal alert)[^.]*)"
)
_PERMITTED = b" is authorized to "
_IDENTITY = re.compile(r"(CertCommonName|Username)\(([^)]*)\)")

log = logging.getLogger("imocap.router")


def log_directive(base: str = "warn") -> str:
    """A RUST_LOG directive: ``base`` for zenoh, with the access-control checks on."""
    return f"{base},{ACL_TARGET}=trace"


def identity(attrs: str) -> str | None:
    """'certificate CN dash-A' / 'user dash-A' from zenoh's subject attributes, or None."""
    found = _IDENTITY.findall(attrs or "")
    names = [("certificate CN " if kind == "CertCommonName" else "user ") + name for kind, name in found]
    return ", ".join(names) or None


class RefusalLog:
    """Reads zenoh's log from fd 1 on a thread (``start()``, before zenoh's log is initialised), or line by line
    (``handle``). ``counts``: how often each refusal was seen."""

    def __init__(self) -> None:
        self.counts: dict[tuple[str, ...], int] = {}
        self._who: dict[str, str] = {}  # zenoh id -> identity
        self._known: set[bytes] = set()  # the subject text of permitted checks already parsed once
        self._evaluating: dict[str, tuple[str, str]] = {}  # thread -> (flow, key) of a permission-caching block
        self._lock = threading.Lock()
        self._out = None

    def start(self) -> None:
        sys.stdout.flush()
        original = os.dup(1)
        read_end, write_end = os.pipe()
        os.dup2(write_end, 1)
        os.close(write_end)
        self._original = original
        self._out = os.fdopen(original, "w", buffering=1)
        sys.stdout = self._out  # Python's own prints bypass the pipe
        threading.Thread(target=self._pump, args=(read_end,), daemon=True).start()

    def stop(self) -> None:
        """Point fd 1 back at the original stdout (once the session is closed): whatever zenoh writes while the
        interpreter exits, when the reading thread no longer runs, cannot fill the pipe and block."""
        if self._out is not None:
            os.dup2(self._original, 1)

    def _pump(self, fd: int) -> None:
        """Read zenoh's log in large chunks: with access control on it writes a line for each permitted message
        (``_PERMITTED``), which are dropped here as bytes, before any decoding."""
        rest = b""
        while chunk := os.read(fd, 1 << 16):
            lines = (rest + chunk).split(b"\n")
            rest = lines.pop()
            for raw in lines:
                try:
                    if not (_PERMITTED in raw and self._allowed_again(raw)):
                        self.handle(raw.decode(errors="replace"))
                except Exception:  # noqa: BLE001 - the pipe must be drained whatever a line holds,
                    log.exception("router: could not read a zenoh log line: %r", raw[:200])  # or zenoh blocks

    def handle(self, raw: str) -> None:
        """One line of zenoh's log."""
        if " is authorized to " in raw and self._allowed_again(raw.encode()):
            return
        line = _ANSI.sub("", raw)
        if ACL_TARGET in line:
            self._access_control(line)
        elif m := _TLS.search(line):
            self._tls(m["cause"].strip())
        else:
            print(raw, file=self._out or sys.stdout, flush=True)

    def _allowed_again(self, raw: bytes) -> bool:
        """A permitted message of a member already known (its subject text parsed once): a substring search
        and a set lookup."""
        end = raw.find(_PERMITTED)
        who = raw[raw.rfind(b": ", 0, end) : end]
        if who in self._known:
            return True
        self._known.add(who)
        return False

    def _access_control(self, line: str) -> None:
        thread = (_THREAD.search(line) or [None, "?"])[1]
        if m := _CACHING.search(line):
            self._evaluating[thread] = (m["flow"], m["key"])
        elif m := _CHECK.search(line):
            if m["attrs"] and identity(m["attrs"]):
                self._who[m["zid"]] = identity(m["attrs"])
            block = self._evaluating.get(thread)
            if not m["cached"] and block == (m["flow"], m["key"]):
                return  # an evaluation while caching, not an attempt
            self._evaluating.pop(thread, None)
            if m["verdict"]:
                self._denied(self._who.get(m["zid"], f"zenoh id {m['zid']}"), m["action"], m["flow"], m["key"])
        elif m := _NO_SUBJECT.search(line):
            self._evaluating.pop(thread, None)
            log.warning(
                "router: ACCESS DENIED: a member (zenoh id %s) matches no access-control subject; everything it "
                "publishes, subscribes or asks for is refused (its certificate's name is in no rules: imocap acl)",
                m["zid"],
            )

    def _count(self, k: tuple[str, ...]) -> int | None:
        """How often ``k`` was seen, when it is worth a line (the 1st, 2nd, 4th, 8th, ... time), else None."""
        with self._lock:
            n = self.counts[k] = self.counts.get(k, 0) + 1
        return n if n & (n - 1) == 0 else None

    def _tls(self, cause: str) -> None:
        n = self._count(("tls", cause))
        if n is not None:
            log.warning(
                "router: TLS REFUSED: a connection failed the handshake (%s; %d time%s): the other side has no "
                "certificate, one of another CA, or does not trust this router's CA (ignore zenoh's hint about the "
                "open-file limit)",
                cause,
                n,
                "" if n == 1 else "s",
            )

    def _denied(self, who: str, action: str, flow: str, key: str) -> None:
        n = self._count((who, action, flow, key))
        if n is not None:
            log.warning(
                "router: ACCESS DENIED: %s may not %s %s on %s (%d time%s)",
                who,
                "send" if flow == "ingress" else "receive",
                action.lower(),
                key,
                n,
                "" if n == 1 else "s",
            )
