"""The lifecycle every service shares: session, liveliness token, status loop, signals, counters.

A service adapter (ingest, fusion, anatomy, pose, store) is thin on top of it::

    with Service("fusion", bus=cfg) as svc:          # opens the session (retrying), token, status
        sub = svc.session.declare_subscriber(...)    # the adapter's own entities
        svc.counters.inc("messages_in")
        svc.wait()                                   # until SIGTERM/SIGINT or svc.stop()
    # leaving the block publishes a STOPPING status, undeclares the token and closes the session

On the bus: token ``imocap/alive/<service>/<instance>``; Status on ``imocap/status/<service>/<instance>``
about once a second with every counter, the rate of each counter over the last period, recent
errors and ``info``. Closing the session is what lets the process exit (docs/bus-notes.md §7).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping

import imocap
from imocap.bus import keys
from imocap.bus.codec import Event, Status
from imocap.bus.config import BusConfig, ConfigError, instance_name
from imocap.bus.session import open_session

log = logging.getLogger("imocap.service")

STARTING, RUNNING, DEGRADED, STOPPING = (Status.STARTING, Status.RUNNING, Status.DEGRADED, Status.STOPPING)


class StartupError(ConfigError):
    """A service cannot start; the message says what to fix (a bad model, an unwritable folder, …)."""


def undeclare_all(entities) -> None:
    """Undeclare subscribers, listeners, queryables and publishers while stopping; a failure is ignored (best
    effort: the session closes next anyway). ``entities``: any iterable, also of (subscriber, listener) pairs."""
    for ent in entities:
        for e in ent if isinstance(ent, tuple) else (ent,):
            try:
                e.undeclare()
            except Exception:  # noqa: BLE001 - best effort while stopping
                pass


class Counters:
    """Thread-safe monotonic counters by name."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._c: dict[str, int] = {}

    def inc(self, name: str, n: int = 1) -> None:
        with self._lock:
            self._c[name] = self._c.get(name, 0) + int(n)

    def set_max(self, name: str, value: int) -> None:
        """Raise a counter to ``value`` (for counts kept elsewhere, e.g. a decoder's stats)."""
        with self._lock:
            if value > self._c.get(name, 0):
                self._c[name] = int(value)

    def update(self, values: Mapping[str, int]) -> None:
        with self._lock:
            for k, v in values.items():
                self._c[k] = int(v)

    def get(self, name: str) -> int:
        with self._lock:
            return self._c.get(name, 0)

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return dict(self._c)


class Service:
    """Session + token + status loop + clean stop. See the module docstring."""

    def __init__(
        self,
        name: str,
        *,
        bus: BusConfig,
        instance: str | None = None,
        version: str = imocap.__version__,
        status_period_s: float = 1.0,
        install_signals: bool = True,
    ) -> None:
        self.name = keys.validate_name("service name", name)
        self.instance = keys.validate_name("instance name", instance_name(given=instance))
        self.bus = bus
        self.version = version
        self.status_period_s = status_period_s
        self.counters = Counters()
        self.info: dict[str, str] = {}
        self.rates: dict[str, float] = {}
        self.stop_event = threading.Event()
        self.state = STARTING
        self.error_count = 0
        self.recent_errors: deque[str] = deque(maxlen=10)
        self.status_hooks: list[Callable[[Service], None]] = []
        self.session = None
        self._token = None
        self._status_pub = None
        self._status_thread: threading.Thread | None = None
        self._install_signals = install_signals
        self._old_handlers: dict[int, object] = {}
        self._t0 = time.monotonic()
        self._last_counts: dict[str, int] = {}
        self._last_t = self._t0
        self._lock = threading.Lock()

    # --- lifecycle

    @property
    def who(self) -> str:
        return f"{self.name}/{self.instance}"

    def start(self) -> Service:
        """Install signal handlers, open the session (retrying), declare token and status; returns self."""
        if self._install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old_handlers[sig] = signal.signal(sig, self._on_signal)
        self.session = open_session(self.bus, stop=self.stop_event, who=self.name)
        self._token = self.session.liveliness().declare_token(keys.alive(self.name, self.instance))
        self._status_pub = self.session.declare_publisher(keys.status(self.name, self.instance))
        self.state = RUNNING
        self._status_thread = threading.Thread(target=self._status_loop, name=f"{self.name}-status", daemon=True)
        self._status_thread.start()
        log.info("%s: on the bus (%s), instance %s", self.name, ", ".join(self.bus.connect) or "router", self.instance)
        return self

    def _on_signal(self, signum, frame) -> None:
        if self.stop_event.is_set():  # second signal: do what the default would
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        log.info("%s: %s received, stopping", self.name, signal.Signals(signum).name)
        self.stop_event.set()

    def stop(self) -> None:
        """Ask the service to stop (what SIGTERM does)."""
        self.stop_event.set()

    @property
    def stopping(self) -> bool:
        return self.stop_event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until a stop is requested (True) or ``timeout`` passes (False)."""
        return self.stop_event.wait(timeout)

    def close(self) -> None:
        """Publish a last STOPPING status, undeclare, close the session, restore signal handlers."""
        self.stop_event.set()
        self.state = STOPPING
        if self._status_thread is not None:
            self._status_thread.join(timeout=2.0)
        if self.session is not None:
            try:
                self.publish_status()
            except Exception:  # noqa: BLE001 - best effort while closing
                pass
            try:
                self.session.close()
            except Exception as e:  # noqa: BLE001
                log.warning("%s: closing the session failed: %s", self.name, e)
            self.session = None
        for sig, h in self._old_handlers.items():
            try:
                signal.signal(sig, h)
            except (ValueError, TypeError):
                pass
        self._old_handlers.clear()

    def __enter__(self) -> Service:
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc) -> None:
        self.close()

    # --- health

    def error(self, message: str) -> None:
        """Count an error, keep it among the recent ones, and log it."""
        with self._lock:
            self.error_count += 1
            self.recent_errors.append(message)
        log.warning("%s", message)

    def set_state(self, state: int) -> None:
        if self.state != STOPPING:
            self.state = state

    def status_message(self) -> Status:
        for hook in self.status_hooks:
            hook(self)
        now = time.monotonic()
        counts = self.counters.snapshot()
        dt = max(now - self._last_t, 1e-9)
        rates = {k: (v - self._last_counts.get(k, 0)) / dt for k, v in counts.items()}
        rates.update(self.rates)
        self._last_counts, self._last_t = counts, now
        with self._lock:
            errors = list(self.recent_errors)
            n_err = self.error_count
        return Status(
            service=self.name,
            instance=self.instance,
            version=self.version,
            state=self.state,
            wall_ns=time.time_ns(),
            uptime_s=now - self._t0,
            host=socket.gethostname(),
            pid=os.getpid(),
            counters=counts,
            rates=rates,
            error_count=n_err,
            recent_errors=errors,
            info=dict(self.info),
        )

    def publish_status(self) -> None:
        if self._status_pub is not None:
            self._status_pub.put(self.status_message().SerializeToString())

    def _status_loop(self) -> None:
        while not self.stop_event.wait(self.status_period_s):
            try:
                self.publish_status()
            except Exception as e:  # noqa: BLE001 - a status failure must not kill the service
                log.warning("%s: status publish failed: %s", self.name, e)

    def publish_event(
        self,
        subject: str,
        kind: int,
        message: str,
        *,
        sensor: str = "",
        t_ns: int = 0,
        values: Mapping[str, float] | None = None,
        labels: Mapping[str, str] | None = None,
        log_it: bool = True,
    ) -> None:
        """Put an Event on ``mocap/<subject>/events`` (and log its message)."""
        if log_it:
            log.info("%s", message)
        if self.session is None:
            return
        ev = Event(
            subject=subject,
            kind=kind,
            t_ns=int(t_ns),
            wall_ns=time.time_ns(),
            sensor=sensor,
            source=self.who,
            message=message,
            values=dict(values or {}),
            labels=dict(labels or {}),
        )
        import zenoh

        self.session.put(keys.events(subject), ev.SerializeToString(), congestion_control=zenoh.CongestionControl.BLOCK)
