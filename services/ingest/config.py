"""Ingest configuration: the ``ingest`` section of the json5 file, then environment, then flags.

    ingest: {
      port: "/dev/ttyUSB0",      // pyserial URL: /dev/ttyUSB0, socket://host:port, rfc2217://host:port, a pty path
      baudrate: 3000000,
      hub_id: null,              // accept frames of this hub only (null: any)
      subject: "demo/s01",       // default subject of the nodes
      part: "icm20602_mmc3416",  // default part model of the nodes (or "mpu9150")
      acc_range_g: 16, gyr_range_dps: 2000,
      calibration: null,         // triad calibration JSON (imocap.core.calibration.triad), by sensor name
      nodes: {                   // hub node id → subject, sensor name, body site, part model
        "1": {sensor: "left_wrist", site: "left_wrist"},
        "6": {sensor: "pelvis", subject: "demo/s02", part: "mpu9150"},
      },
      batch_samples: 10, max_batch_latency_ms: 20,
      node_timeout_s: 1.0,       // a node silent this long is reported lost (the others go on)
      reopen_initial_s: 0.1, reopen_max_s: 2.0,
      send_start: true,          // write a START command to the hub after each open
      ble: [{address: "C0:FF:EE:00:00:07", node: 7}],   // optional BLE nodes (extra 'ble')
    }

Environment: IMOCAP_INGEST_PORT, IMOCAP_SUBJECT, IMOCAP_INGEST_NODES ("1=left_wrist,2=right_wrist"),
IMOCAP_INGEST_CALIBRATION, IMOCAP_INGEST_PART.

Every number and true/false is checked by :class:`imocap.bus.layered.Layered`: a null, a value of the wrong
type ("fast", a quoted "false") or one out of range is a ConfigError naming the setting and the file. Whole
numbers: baudrate, batch_samples, read_size ≥ 1; hub_id 0–255 (or null); node ids 1–255; acc_range_g and
gyr_range_dps ≥ 1 (the part model says which ranges it has). Durations: node_timeout_s, reopen_initial_s,
reopen_max_s > 0; max_batch_latency_ms ≥ 0 (0: no waiting, every read flushes). send_start: true or false.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from imocap.bus import keys
from imocap.bus.config import ConfigError
from imocap.bus.layered import Layered
from imocap.core.hub.parts import DEFAULT_PART, PartError, PartModel, part_model

#: Default node map (the six sensor sites, nodes 1–6), used when no nodes are configured.
DEFAULT_SENSORS = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis")
DEFAULT_SUBJECT = "demo/s01"

_KNOWN = {
    "port",
    "baudrate",
    "hub_id",
    "subject",
    "part",
    "acc_range_g",
    "gyr_range_dps",
    "calibration",
    "nodes",
    "batch_samples",
    "max_batch_latency_ms",
    "node_timeout_s",
    "reopen_initial_s",
    "reopen_max_s",
    "send_start",
    "ble",
    "read_size",
}
_NODE_KNOWN = {"sensor", "site", "subject", "part", "acc_range_g", "gyr_range_dps"}
_BLE_EXAMPLE = '{address: "C0:FF:EE:00:00:07", node: 7}'


@dataclass(frozen=True)
class NodeConfig:
    node_id: int
    subject: str
    sensor: str
    site: str
    part: PartModel


@dataclass(frozen=True)
class BleNode:
    address: str
    node_id: int


@dataclass(frozen=True)
class IngestConfig:
    port: str | None
    nodes: dict[int, NodeConfig]
    baudrate: int = 3_000_000
    hub_id: int | None = None
    calibration: str | None = None
    batch_samples: int = 10
    max_batch_latency_ms: float = 20.0
    node_timeout_s: float = 1.0
    reopen_initial_s: float = 0.1
    reopen_max_s: float = 2.0
    send_start: bool = True
    read_size: int = 65536
    ble: tuple[BleNode, ...] = field(default_factory=tuple)
    source_file: str | None = None  # where the configuration came from, for error messages

    @property
    def subjects(self) -> list[str]:
        return sorted({n.subject for n in self.nodes.values()})


def parse_nodes_spec(spec: str) -> dict[str, dict]:
    """``"1=left_wrist,2=right_wrist"`` (optionally ``1=demo/s02:left_wrist``) → a nodes section."""
    out: dict[str, dict] = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        if "=" not in item:
            raise ConfigError(f"node spec {item!r} must be ID=SENSOR or ID=SITE/PERSON:SENSOR, e.g. 1=left_wrist")
        nid, rhs = item.split("=", 1)
        node: dict[str, Any] = {}
        if ":" in rhs:
            node["subject"], rhs = rhs.split(":", 1)
        node["sensor"] = rhs
        out[nid.strip()] = node
    return out


def load_ingest_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    port: str | None = None,
    subject: str | None = None,
    nodes: str | None = None,
    calibration: str | None = None,
    part: str | None = None,
    source_file: str | None = None,
) -> IngestConfig:
    """Merge file section, environment and flags; raise ConfigError saying what to fix."""
    layers = Layered.of("ingest", doc, env, known=_KNOWN, source_file=source_file)
    where, sec = layers.where, layers.file
    acc_range_g = layers.integer("acc_range_g", None, 16)
    gyr_range_dps = layers.integer("gyr_range_dps", None, 2000)
    port = layers.pick("port", port, "IMOCAP_INGEST_PORT")
    default_subject = layers.pick("subject", subject, "IMOCAP_SUBJECT", DEFAULT_SUBJECT)
    default_part = layers.pick("part", part, "IMOCAP_INGEST_PART", DEFAULT_PART)
    calibration = layers.pick("calibration", calibration, "IMOCAP_INGEST_CALIBRATION")
    nodes_sec = sec.get("nodes")
    spec = nodes or layers.env.get("IMOCAP_INGEST_NODES")
    if spec:
        nodes_sec = parse_nodes_spec(spec)
    if nodes_sec is None:
        nodes_sec = {str(i + 1): {"sensor": s} for i, s in enumerate(DEFAULT_SENSORS)}
    if not isinstance(nodes_sec, dict) or not nodes_sec:
        raise ConfigError(f'{where}: "nodes" must map node ids to sensors, e.g. {{"1": {{sensor: "left_wrist"}}}}')
    try:
        keys.validate_subject(default_subject)
    except keys.BadKey as e:
        raise ConfigError(f"{where}: ingest.subject: {e}") from None
    out: dict[int, NodeConfig] = {}
    seen: dict[tuple[str, str], int] = {}
    for nid_text, node in nodes_sec.items():
        try:
            nid = int(nid_text)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: node id {nid_text!r} is not a number; node ids are 1–255") from None
        if not 1 <= nid <= 255:
            raise ConfigError(f"{where}: node id {nid} is out of range; hub node ids are 1–255")
        if isinstance(node, str):
            node = {"sensor": node}
        if not isinstance(node, dict) or "sensor" not in node:
            raise ConfigError(f'{where}: node {nid} needs a "sensor" name, e.g. {{sensor: "left_wrist"}}')
        bad = set(node) - _NODE_KNOWN
        if bad:
            raise ConfigError(f"{where}: node {nid} has unknown setting(s) {sorted(bad)}; known: {sorted(_NODE_KNOWN)}")
        subj = node.get("subject", default_subject)
        try:
            keys.validate_subject(subj)
            keys.validate_name("sensor name", node["sensor"])
        except keys.BadKey as e:
            raise ConfigError(f"{where}: node {nid}: {e}") from None
        acc_g = layers.whole(f"nodes.{nid}.acc_range_g", node["acc_range_g"]) if "acc_range_g" in node else acc_range_g
        gyr_dps = (
            layers.whole(f"nodes.{nid}.gyr_range_dps", node["gyr_range_dps"])
            if "gyr_range_dps" in node
            else gyr_range_dps
        )
        try:
            pm = part_model(node.get("part", default_part), acc_g, gyr_dps)
        except PartError as e:
            raise ConfigError(f"{where}: node {nid}: {e}") from None
        if (subj, node["sensor"]) in seen:
            raise ConfigError(
                f"{where}: nodes {seen[(subj, node['sensor'])]} and {nid} are both {subj} {node['sensor']}; "
                "give each node its own sensor name"
            )
        seen[(subj, node["sensor"])] = nid
        out[nid] = NodeConfig(nid, subj, node["sensor"], node.get("site", node["sensor"]), pm)
    ble_sec = sec.get("ble") or []
    if not isinstance(ble_sec, list):
        raise ConfigError(f"{where}: ingest.ble must be a list of BLE nodes, e.g. {_BLE_EXAMPLE}")
    ble_nodes = []
    for i, b in enumerate(ble_sec):
        if not isinstance(b, dict) or not isinstance(b.get("address"), str) or not b["address"] or "node" not in b:
            raise ConfigError(f"{where}: ingest.ble[{i}] must be like {_BLE_EXAMPLE} (got {b!r})")
        ble_nodes.append(BleNode(b["address"], layers.whole(f"ble[{i}].node", b["node"], low=1, high=255)))
    ble = tuple(ble_nodes)
    for b in ble:
        if b.node_id not in out:
            raise ConfigError(f'{where}: BLE device {b.address} is node {b.node_id}, which is not under "nodes"')
    if not port and not ble:
        raise ConfigError(
            f"{where}: no hub port; give --port (or IMOCAP_INGEST_PORT, or ingest.port), e.g. /dev/ttyUSB0, "
            "socket://127.0.0.1:5760 or a pty path from 'imocap hub-sim'"
        )
    hub_id = sec.get("hub_id")  # null (the default): frames of any hub
    return IngestConfig(
        port=port,
        nodes=out,
        baudrate=layers.integer("baudrate", None, 3_000_000),
        hub_id=None if hub_id is None else layers.whole("hub_id", hub_id, low=0, high=255),
        calibration=calibration,
        batch_samples=layers.integer("batch_samples", None, 10),
        max_batch_latency_ms=layers.number("max_batch_latency_ms", None, 20.0, allow_zero=True),
        node_timeout_s=layers.number("node_timeout_s", None, 1.0),
        reopen_initial_s=layers.number("reopen_initial_s", None, 0.1),
        reopen_max_s=layers.number("reopen_max_s", None, 2.0),
        send_start=layers.boolean("send_start", None, None, True),
        read_size=layers.integer("read_size", None, 65536),
        ble=ble,
        source_file=source_file,
    )
