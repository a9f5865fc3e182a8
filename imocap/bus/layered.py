"""One service's settings in layers: its section of the json5 file, then environment variables, then
command-line flags (later wins), with the checks every service makes the same way.

A service's configuration module keeps only what is its own (which settings exist, what they mean,
how they are checked beyond "a positive number")::

    s = Layered.of("fusion", doc, env, known={"shard", "rate_hz", ...}, source_file=path)
    shard = s.pick("shard", flag=shard, env_var="IMOCAP_FUSION_SHARD", default="0/1")
    wait = s.number("batch_wait_ms", batch_wait_ms, 2.0, allow_zero=True)
    block = s.integer("max_block_samples", None, 2000)   # a whole number ≥ 1

:meth:`Layered.boolean` reads a true/false setting the same way (the environment may spell it
true/false, 1/0 or yes/no; the file must hold json5 ``true`` or ``false``).

Messages start with where the settings came from (the file's path, else "the <section> configuration")
and name a setting as ``<section>.<key>``, e.g. ``site.json5: fusion.rate_hz must be a number (got 'fast')``.
The file itself is read by :func:`imocap.bus.config.read_file` (or ``load_document``); the bus section by
:func:`imocap.bus.config.bus_config`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imocap.bus.config import ConfigError

#: How an environment variable may spell a boolean (case and surrounding blanks do not matter).
TRUE_WORDS = ("true", "1", "yes")
FALSE_WORDS = ("false", "0", "no")


@dataclass(frozen=True)
class Layered:
    """The three layers of one section: ``file`` (the section's values), ``env``, and flags passed per call."""

    section: str  # the section's name in the file, e.g. "ingest"
    file: Mapping[str, Any]  # the file's section ({} when the file has none)
    env: Mapping[str, str]  # environment variables
    where: str  # where the settings came from, the prefix of every message

    @classmethod
    def of(
        cls,
        section: str,
        doc: Mapping[str, Any] | None,
        env: Mapping[str, str] | None,
        *,
        known: Collection[str],
        source_file: str | None = None,
    ) -> Layered:
        """The layers of ``doc[section]`` (doc: the whole file, None or {} for none) and ``env``
        (None: ``os.environ``); raise ConfigError naming any setting of the section not in ``known``."""
        env = os.environ if env is None else env
        where = source_file or f"the {section} configuration"
        values = dict((doc or {}).get(section) or {})
        unknown = set(values) - set(known)
        if unknown:
            raise ConfigError(
                f"{where}: unknown {section} setting(s) {sorted(unknown)}; known: {', '.join(sorted(known))}"
            )
        return cls(section, values, env, where)

    def pick(self, key: str, flag: Any = None, env_var: str | None = None, default: Any = None) -> Any:
        """The flag, else the environment variable ``env_var``, else the file's ``key``, else ``default``.

        A false value (None, "", an empty list, 0) counts as not given and the next layer is asked; with no
        default, a false file value is returned as it is.
        """
        value = flag or (self.env.get(env_var) if env_var else None) or self.file.get(key)
        return value if default is None else value or default

    def number(self, key: str, flag: float | None, default: float, *, allow_zero: bool = False) -> float:
        """Setting ``key`` as a float > 0 (≥ 0 with ``allow_zero``), for settings with no environment variable:
        the flag when given (not None, so a 0 is checked rather than skipped), else the file's value (a null there
        is checked too, and refused), else ``default``. ConfigError as :meth:`positive`."""
        return self.positive(key, flag if flag is not None else self.file.get(key, default), allow_zero=allow_zero)

    def positive(self, key: str, value: Any, *, allow_zero: bool = False) -> float:
        """``value`` of setting ``key`` as a float > 0 (≥ 0 with ``allow_zero``); ConfigError naming the
        setting and the source when it is not a number or out of range."""
        try:
            if isinstance(value, bool):  # json5 true/false is not a number, though float(True) is 1.0
                raise TypeError
            v = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{self.where}: {self.section}.{key} must be a number (got {value!r})") from None
        if not (v > 0 or (allow_zero and v == 0)):
            raise ConfigError(f"{self.where}: {self.section}.{key} must be {'≥' if allow_zero else '>'} 0 (got {v:g})")
        return v

    def integer(self, key: str, flag: int | None, default: int, *, low: int = 1, high: int | None = None) -> int:
        """Setting ``key`` as a whole number in ``[low, high]`` (``high`` None: no upper bound), layered as
        :meth:`number`: the flag when given (not None), else the file's value (a null there is refused), else
        ``default``. ConfigError as :meth:`whole`."""
        return self.whole(key, flag if flag is not None else self.file.get(key, default), low=low, high=high)

    def whole(self, key: str, value: Any, *, low: int = 1, high: int | None = None) -> int:
        """``value`` of setting ``key`` as an int in ``[low, high]``: an int, a float without a fraction
        (``3e6``) or a string of one (from the environment); ConfigError naming the setting and the source for
        anything else (null, true/false, ``2.5``, ``"fast"``, a list) and for a number out of range."""
        v: int | None = None
        if not isinstance(value, bool):
            if isinstance(value, int):
                v = value
            else:
                try:
                    f = float(value.strip() if isinstance(value, str) else value)
                except (TypeError, ValueError):
                    f = math.nan
                if math.isfinite(f) and f == int(f):
                    v = int(f)
        if v is None:
            raise ConfigError(f"{self.where}: {self.section}.{key} must be a whole number (got {value!r})")
        if v < low or (high is not None and v > high):
            bound = f"≥ {low}" if high is None else f"{low}–{high}"
            raise ConfigError(f"{self.where}: {self.section}.{key} must be {bound} (got {v})")
        return v

    def boolean(self, key: str, flag: bool | None = None, env_var: str | None = None, default: bool = False) -> bool:
        """Setting ``key`` as a bool: the flag when given (not None), else the environment variable ``env_var``
        when set and not blank (``true``/``false``, ``1``/``0``, ``yes``/``no``, any case), else the file's value,
        which must be json5 ``true`` or ``false`` (a null, a number or a quoted string is refused, so that
        ``"false"`` can never turn into True), else ``default``. ConfigError naming the setting and the
        source otherwise."""
        if flag is not None:
            if isinstance(flag, bool):
                return flag
            raise ConfigError(f"{self.section}.{key}: the flag must be true or false (got {flag!r})")
        text = self.env.get(env_var) if env_var else None
        if text is not None and text.strip():
            word = text.strip().lower()
            if word in TRUE_WORDS or word in FALSE_WORDS:
                return word in TRUE_WORDS
            raise ConfigError(
                f"environment variable {env_var}={text!r}: {self.section}.{key} must be true or false "
                f"(also {'/'.join(TRUE_WORDS[1:])} or {'/'.join(FALSE_WORDS[1:])})"
            )
        value = self.file.get(key, default)
        if isinstance(value, bool):
            return value
        hint = ""
        if isinstance(value, str) and value.strip().lower() in TRUE_WORDS + FALSE_WORDS:
            hint = f"; write {key}: {str(value.strip().lower() in TRUE_WORDS).lower()} without quotes"
        raise ConfigError(f"{self.where}: {self.section}.{key} must be true or false (got {value!r}){hint}")

    def shard(self, flag: str | None, env_var: str) -> tuple[int, int]:
        """Setting ``shard``: replica i of n as ``"i/n"`` (default "0/1": everything) → (i, n); ConfigError else.
        ``"ordinal/n"``: i is the number at the end of the host name (``$HOSTNAME``, else the system's), so the
        pods ``fusion-0`` … ``fusion-<n-1>`` of a Kubernetes StatefulSet share one setting (deploy/k8s)."""
        import socket

        from imocap.core.fusion.sharding import parse_shard, resolve_ordinal

        text = str(self.pick("shard", flag, env_var, "0/1"))
        host = self.env.get("HOSTNAME") or socket.gethostname()
        try:
            return parse_shard(resolve_ordinal(text, host))
        except ValueError as e:
            hint = "" if resolve_ordinal(text, "x-0") == text else f" (i from the host name {host!r}: n = replicas)"
            raise ConfigError(f"{self.where}: {e}{hint}; replica i of n is --shard i/n with 0 ≤ i < n") from None

    def subjects(self, flag: str | None = None, env_var: str | None = None) -> tuple[str, ...]:
        """Setting ``subjects``: '<site>/<person>' patterns ('*' for any chunk; '*' alone is '*/*'), from the
        flag or environment as one comma-separated string, or the file's list; default ('*/*',). Duplicates
        go; ConfigError naming a pattern that is not two valid chunks."""
        value = self.pick("subjects", flag, env_var, ["*/*"])
        if isinstance(value, str):
            value = [s for s in value.split(",") if s.strip()]
        return tuple(dict.fromkeys(self._subject_pattern(str(s)) for s in value))

    def _subject_pattern(self, text: str) -> str:
        from imocap.bus import keys

        parts = text.strip().split("/")
        if len(parts) == 1 and parts[0] == "*":
            parts = ["*", "*"]
        if len(parts) != 2:
            raise ConfigError(f"{self.where}: subject pattern {text!r} must be '<site>/<person>' (either may be '*')")
        for what, p in zip(("site", "person"), parts, strict=True):
            if p != "*":
                try:
                    keys.validate_name(what, p)
                except keys.BadKey as e:
                    raise ConfigError(f"{self.where}: subject pattern {text!r}: {e}") from None
        return "/".join(parts)

    def state_dir(self, flag: str | None, env_var: str, service: str) -> Path | None:
        """Setting ``state_dir``: the flag, else ``env_var`` (an empty value is given: it means none), else the
        file, else :func:`default_state_dir` of ``service``; '', 'none' or 'off' give None (keep no state)."""
        sd = flag if flag is not None else self.env.get(env_var, self.file.get("state_dir"))
        if sd is None:
            return default_state_dir(service, self.env)
        if str(sd).strip().lower() in ("", "none", "off"):
            return None
        return Path(str(sd)).expanduser()


def default_state_dir(service: str, env: Mapping[str, str] | None = None) -> Path:
    """``$XDG_STATE_HOME/imocap/<service>``, or ``~/.local/state/imocap/<service>``."""
    env = os.environ if env is None else env
    base = env.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "imocap" / service
