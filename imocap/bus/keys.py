"""Every key expression of the bus: builders, subscription patterns and a parser.

A subject id is two chunks, ``<site>/<person>`` (e.g. ``demo/s01``), so a site's dashboards and
access rules select ``mocap/<site>/**``. Names (site, person, sensor, service, instance) are single
key chunks of letters, digits, ``_``, ``-`` and ``.``, starting with a letter or digit; they can never
contain the wildcard or separator characters ``* $ ? # /``. docs/keys.md has the same table.

    >>> imu_raw("demo/s01", "left_wrist")
    'mocap/demo/s01/imu/left_wrist/raw'
    >>> parse("mocap/demo/s01/imu/left_wrist/raw")
    ParsedKey(kind='raw', subject='demo/s01', sensor='left_wrist', service=None, instance=None)
    >>> pattern("raw")
    'mocap/*/*/imu/*/raw'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

MOCAP = "mocap"
IMOCAP = "imocap"

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")


class BadKey(ValueError):
    """A name or key is not valid on the bus; the message says which and what is allowed."""


@dataclass(frozen=True)
class KeyKind:
    """One row of the key table: its template, payload message and rate."""

    name: str
    template: str  # chunks; {site}, {person}, {sensor}, {service}, {instance} are fields
    message: str | None  # protobuf message name in imocap.v1, or None (queryable / token)
    rate: str
    meaning: str

    @property
    def chunks(self) -> tuple[str, ...]:
        return tuple(self.template.split("/"))

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(c[1:-1] for c in self.chunks if c.startswith("{"))


#: The key table; docs/keys.md documents it, in this order.
KINDS: tuple[KeyKind, ...] = (
    KeyKind(
        "raw",
        "mocap/{site}/{person}/imu/{sensor}/raw",
        "ImuBatch",
        "60–1000 Hz, ~10 samples a message",
        "one sensor's raw samples in SI units (the per-sensor form of earlier writers; still read)",
    ),
    KeyKind(
        "orientation",
        "mocap/{site}/{person}/imu/{sensor}/orientation",
        "OrientationBatch",
        "same as raw",
        "sensor orientation, covariance, gyro bias (fusion's answer to per-sensor raw)",
    ),
    KeyKind(
        "raw_bundle",
        "mocap/{site}/{person}/imu/raw",
        "ImuBundle",
        "one a tick (~100 Hz)",
        "raw of all the subject's sensors that an ingest tick completed, one message (ingest; docs/keys.md Bundles)",
    ),
    KeyKind(
        "orientation_bundle",
        "mocap/{site}/{person}/imu/orientation",
        "OrientationBundle",
        "one per raw bundle",
        "orientations fusion computed in a tick for the subject's sensors, one message (fusion)",
    ),
    KeyKind(
        "segments",
        "mocap/{site}/{person}/segments",
        "SegmentFrames",
        "60 Hz",
        "body-segment orientations with σ and stale flags (anatomy)",
    ),
    KeyKind(
        "joints",
        "mocap/{site}/{person}/joints",
        "JointAngles",
        "60 Hz",
        "ISB / Euler joint angles where adjacent segments exist (anatomy)",
    ),
    KeyKind(
        "pose", "mocap/{site}/{person}/pose", "PoseFrame", "60 Hz", "24 exp-maps with aleatoric and epistemic σ (pose)"
    ),
    KeyKind(
        "events",
        "mocap/{site}/{person}/events",
        "Event",
        "sparse",
        "calibration accepted, drift correction applied, sensor lost, mode switched, port lost",
    ),
    KeyKind(
        "anatomy_calibrate",
        "mocap/{site}/{person}/anatomy/calibrate",
        None,
        "on demand",
        "queryable: guided calibration steps (anatomy)",
    ),
    KeyKind(
        "history",
        "mocap/{site}/{person}/history",
        None,
        "on demand",
        "queryable served by store: archived messages of the subject",
    ),
    KeyKind(
        "status",
        "imocap/status/{service}/{instance}",
        "Status",
        "1 Hz",
        "service health: counters, rates, errors, version",
    ),
    KeyKind("alive", "imocap/alive/{service}/{instance}", None, "—", "liveliness token of a running service instance"),
)

KIND: dict[str, KeyKind] = {k.name: k for k in KINDS}


@dataclass(frozen=True)
class ParsedKey:
    """What a concrete key names. Fields a kind does not have are None."""

    kind: str
    subject: str | None = None
    sensor: str | None = None
    service: str | None = None
    instance: str | None = None

    @property
    def site(self) -> str | None:
        return self.subject.split("/")[0] if self.subject else None

    @property
    def person(self) -> str | None:
        return self.subject.split("/")[1] if self.subject else None


def validate_name(what: str, name: str) -> str:
    """Return ``name`` if it is a valid key chunk, else raise BadKey saying what ``what`` must look like."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise BadKey(
            f"bad {what} {name!r}: use one key chunk of letters, digits, '_', '-' or '.', starting with a letter "
            "or digit (no '/', '*', '$', '?', '#', spaces; at most 64 characters)"
        )
    return name


def split_subject(subject: str) -> tuple[str, str]:
    """``"demo/s01"`` → ``("demo", "s01")``; raise BadKey unless it is exactly two valid chunks."""
    parts = subject.split("/") if isinstance(subject, str) else []
    if len(parts) != 2:
        raise BadKey(f"bad subject {subject!r}: a subject id is two chunks '<site>/<person>', e.g. 'demo/s01'")
    return validate_name("site", parts[0]), validate_name("person", parts[1])


def validate_subject(subject: str) -> str:
    split_subject(subject)
    return subject


def subject_id(site: str, person: str) -> str:
    """The subject id ``<site>/<person>``."""
    return f"{validate_name('site', site)}/{validate_name('person', person)}"


def build(kind: str, **fields: str) -> str:
    """The concrete key of ``kind`` with every field given (``subject`` may stand for site and person)."""
    spec = _kind(kind)
    values = _fields(spec, fields, wildcards=False)
    return spec.template.format(**values)


def pattern(kind: str, **fields: str) -> str:
    """A subscription key expression for ``kind``: fields not given (or given as ``*``) are wildcards.

    ``pattern("raw", subject="demo/s01")`` → ``mocap/demo/s01/imu/*/raw``;
    ``pattern("raw", site="demo")`` → ``mocap/demo/*/imu/*/raw``.
    """
    spec = _kind(kind)
    values = _fields(spec, fields, wildcards=True)
    return spec.template.format(**values)


def parse(key: str) -> ParsedKey | None:
    """What a concrete key names, or None if it is not one of ours."""
    chunks = str(key).split("/")
    for spec in KINDS:
        tmpl = spec.chunks
        if len(tmpl) != len(chunks):
            continue
        got: dict[str, str] = {}
        for t, c in zip(tmpl, chunks, strict=True):
            if t.startswith("{"):
                if not _NAME.match(c):
                    break
                got[t[1:-1]] = c
            elif t != c:
                break
        else:
            subject = f"{got.pop('site')}/{got.pop('person')}" if "site" in got else None
            return ParsedKey(kind=spec.name, subject=subject, **got)
    return None


def message_for_key(key: str) -> str | None:
    """Name of the protobuf message carried on ``key`` (None for tokens, queryables and foreign keys)."""
    p = parse(key)
    return KIND[p.kind].message if p else None


# Named builders: one per row of the table.


def imu_raw(subject: str, sensor: str) -> str:
    return build("raw", subject=subject, sensor=sensor)


def imu_orientation(subject: str, sensor: str) -> str:
    return build("orientation", subject=subject, sensor=sensor)


def imu_raw_bundle(subject: str) -> str:
    return build("raw_bundle", subject=subject)


def imu_orientation_bundle(subject: str) -> str:
    return build("orientation_bundle", subject=subject)


#: per-sensor kind of each bundle kind (a bundle's batch is what the per-sensor key carries)
BUNDLED = {"raw_bundle": "raw", "orientation_bundle": "orientation"}


def batch_key(bundle_key: str, sensor: str) -> str:
    """The per-sensor key one batch of a bundle would have alone.

    >>> batch_key("mocap/demo/s01/imu/raw", "left_wrist")
    'mocap/demo/s01/imu/left_wrist/raw'
    """
    p = parse(bundle_key)
    if p is None or p.kind not in BUNDLED:
        raise BadKey(f"{bundle_key!r} is not a bundle key (mocap/<site>/<person>/imu/raw or .../imu/orientation)")
    return build(BUNDLED[p.kind], subject=p.subject, sensor=sensor)


def segments(subject: str) -> str:
    return build("segments", subject=subject)


def joints(subject: str) -> str:
    return build("joints", subject=subject)


def pose(subject: str) -> str:
    return build("pose", subject=subject)


def events(subject: str) -> str:
    return build("events", subject=subject)


def anatomy_calibrate(subject: str) -> str:
    return build("anatomy_calibrate", subject=subject)


def history(subject: str) -> str:
    return build("history", subject=subject)


def status(service: str, instance: str) -> str:
    return build("status", service=service, instance=instance)


def alive(service: str, instance: str) -> str:
    return build("alive", service=service, instance=instance)


def subject_all(subject: str) -> str:
    """Everything of one subject: ``mocap/<site>/<person>/**``."""
    return f"{MOCAP}/{validate_subject(subject)}/**"


def site_all(site: str) -> str:
    """Everything of one site: ``mocap/<site>/**`` (dashboards, access rules)."""
    return f"{MOCAP}/{validate_name('site', site)}/**"


def _kind(kind: str) -> KeyKind:
    try:
        return KIND[kind]
    except KeyError:
        raise BadKey(f"unknown key kind {kind!r} (known: {', '.join(KIND)})") from None


def _fields(spec: KeyKind, fields: dict[str, str], wildcards: bool) -> dict[str, str]:
    fields = dict(fields)
    if "subject" in fields:
        subject = fields.pop("subject")
        if wildcards and subject in ("*", "*/*"):
            fields.setdefault("site", "*")
            fields.setdefault("person", "*")
        else:
            site, person = (subject.split("/") + ["*"])[:2] if wildcards else split_subject(subject)
            fields.setdefault("site", site)
            fields.setdefault("person", person)
    unknown = set(fields) - set(spec.fields)
    if unknown:
        raise BadKey(f"key kind {spec.name!r} has no field(s) {sorted(unknown)} (fields: {', '.join(spec.fields)})")
    out = {}
    for f in spec.fields:
        v = fields.get(f)
        if v is None or (wildcards and v == "*"):
            if not wildcards:
                raise BadKey(f"key kind {spec.name!r} needs {f!r} ({spec.template})")
            out[f] = "*"
        else:
            out[f] = validate_name(f, v)
    return out
