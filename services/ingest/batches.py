"""What the ingest pipeline hands on: a tick's batches as columns, and the bundles written from them.

The pipeline emits its batches as one array per field with the batches' rows one after another
(sensor-major), the form :func:`imocap.bus.columns.encode_bundle` writes a bundle from without a protobuf
object per batch; the bytes equal :func:`imocap.bus.codec.encode_imu_bundle` of the same batches as
ImuSamples (``Batches.samples``), which tests/services/ingest/test_ingest_fast_path.py holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.bus.codec import ImuSamples
from imocap.bus.columns import encode_bundle, imu_head
from services.ingest.config import NodeConfig

#: The columns of a Batches, as ImuSamples names them.
COLUMNS = ("t_ns", "rx_ns", "seq", "acc", "gyr", "mag", "temp", "status")


@dataclass(frozen=True)
class Batches:
    """B batches, batch i of node ``node[i]`` (index into the pipeline's nodes) with ``counts[i]`` samples: rows
    sum(counts[:i]) … + counts[i] of every column. Columns [N, ...], N = sum(counts): t_ns, rx_ns int64 ns (hub
    time, host receive time), seq uint64, acc [N, 3] m/s², gyr [N, 3] rad/s, mag [N, 3] µT (NaN where absent),
    temp °C (NaN where absent), status uint32. ``hub_id``: the hub of the latest frames when they were cut."""

    node: list[int] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    hub_id: int = 0

    def __len__(self) -> int:
        return len(self.node)

    @property
    def n_samples(self) -> int:
        return sum(self.counts)


class BatchWriter:
    """Batches of the pipeline's ``nodes`` as ImuSamples or as bundles, one per subject (``calibrated[k]``:
    whether node k's samples are calibrated)."""

    def __init__(self, nodes: list[NodeConfig], calibrated: list[bool]) -> None:
        self.nodes = nodes
        self.calibrated = calibrated
        self._heads: dict[tuple[int, int], bytes] = {}
        self._one_subject = len({n.subject for n in nodes}) <= 1

    def samples(self, b: Batches) -> list[ImuSamples]:
        """Each batch as its own ImuSamples (arrays are views of the columns)."""
        out, start = [], 0
        for k, n in zip(b.node, b.counts, strict=True):
            rows = slice(start, start + n)
            node = self.nodes[k]
            c = {f: b.columns[f][rows] for f in COLUMNS}
            out.append(
                ImuSamples(
                    subject=node.subject,
                    sensor=node.sensor,
                    node_id=node.node_id,
                    hub_id=b.hub_id,
                    part=node.part.name,
                    calibrated=self.calibrated[k],
                    **c,
                )  # fmt: skip
            )
            start += n
        return out

    def bundles(self, b: Batches) -> list[tuple[str, bytes]]:
        """``(subject, ImuBundle payload)`` per subject, in the order of each subject's first batch, its batches
        in their order (what :func:`imocap.bus.codec.encode_imu_bundle` writes of ``samples(b)`` grouped so)."""
        if not b.node:
            return []
        subjects = [self.nodes[k].subject for k in b.node]
        if self._one_subject or len(set(subjects)) == 1:
            return [(subjects[0], self._bundle(subjects[0], b.node, b.counts, b.columns, b.hub_id))]
        row_subject = np.repeat(np.array(subjects), b.counts)
        out = []
        for s in dict.fromkeys(subjects):
            mine = [i for i, x in enumerate(subjects) if x == s]
            rows = row_subject == s
            columns = {f: a[rows] for f, a in b.columns.items()}
            out.append((s, self._bundle(s, [b.node[i] for i in mine], [b.counts[i] for i in mine], columns, b.hub_id)))
        return out

    def _bundle(self, subject: str, node: list[int], counts: list[int], columns, hub_id: int) -> bytes:
        return encode_bundle("ImuBatch", subject, [self._head(k, hub_id) for k in node], counts, columns)

    def _head(self, k: int, hub_id: int) -> bytes:
        got = self._heads.get((k, hub_id))
        if got is None:
            n = self.nodes[k]
            got = self._heads[(k, hub_id)] = imu_head(
                n.subject, n.sensor, node_id=n.node_id, hub_id=hub_id, part=n.part.name, calibrated=self.calibrated[k]
            )
        return got
