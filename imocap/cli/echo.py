"""``imocap echo KEYEXPR``: print live bus messages, decoded by key; ``imocap health``: is a service alive."""

from __future__ import annotations

import json
import sys
import threading
import time

import numpy as np
import typer

from imocap.cli.errors import CliError


def _fmt(a, n: int = 3) -> str:
    a = np.asarray(a, dtype=float).ravel()[:n]
    return "(" + ", ".join(f"{v:.3g}" for v in a) + ")"


#: Joints a pose line shows: (label, SMPL joint index).
POSE_JOINTS = (("knee L", 4), ("knee R", 5), ("hip L", 1), ("hip R", 2), ("elbow L", 18), ("elbow R", 19))


def _pose_joints(m) -> str:
    """'knee L 32°±4° …': each shown joint's rotation angle and its total 1-σ (root-sum-square of the components)."""
    var = np.zeros_like(m.joint_rotvec)
    for part in (m.sigma_aleatoric, m.sigma_epistemic):
        if part is not None:
            var = var + part**2
    out = []
    for label, j in POSE_JOINTS:
        angle = np.degrees(np.linalg.norm(m.joint_rotvec[j]))
        out.append(f"{label} {angle:.0f}°±{np.degrees(np.sqrt(var[j].sum())):.0f}°")
    return " ".join(out)


def _imu_values(m) -> str:
    return f"acc={_fmt(m.acc[0])} m/s² gyr={_fmt(m.gyr[0])} rad/s mag={_fmt(m.mag[0])} µT"


def _bundle(batches: list) -> str:
    """A bundle in a line: its batches, sensors and samples, time span, and the first sensor's first values."""
    from imocap.bus import codec

    imu = bool(batches) and isinstance(batches[0], codec.ImuSamples)
    name = "ImuBundle" if imu else "OrientationBundle"
    full = [b for b in batches if len(b)]
    head = (
        f"{name} {len(batches)} batches of {len({b.sensor for b in batches})} sensors, {sum(map(len, batches))} samples"
    )
    if not full:
        return head
    t0, t1 = min(int(b.t_ns[0]) for b in full), max(int(b.t_ns[-1]) for b in full)
    first = full[0]
    values = _imu_values(first) if imu else f"q={_fmt(first.q_world_from_sensor[0], 4)}"
    return f"{head} t={t0 / 1e9:.3f}..{t1 / 1e9:.3f} s; {first.sensor} {values}"


def summary(key: str, payload: bytes) -> str:
    """One line that says what a message holds."""
    from imocap.bus import codec

    try:
        m = codec.decode(key, payload)
    except codec.CodecError as e:
        return f"{key}  <{len(payload)} bytes: {e}>"
    if isinstance(m, list):  # a bundle's batches
        return f"{key}  {_bundle(m)}"
    if isinstance(m, codec.ImuSamples):
        T = len(m)
        if T == 0:
            return f"{key}  ImuBatch T=0"
        seq = f" seq {int(m.seq[0])}..{int(m.seq[-1])}" if m.seq is not None else ""
        return f"{key}  ImuBatch T={T} t={m.t_ns[0] / 1e9:.3f}..{m.t_ns[-1] / 1e9:.3f} s{seq} {_imu_values(m)}"
    if isinstance(m, codec.Orientations):
        return f"{key}  OrientationBatch T={len(m)} q={_fmt(m.q_world_from_sensor[0], 4)}" if len(m) else key
    if isinstance(m, codec.Segments):
        extra = ""
        if len(m) and m.sigma is not None:
            extra = f" σ={np.degrees(np.mean(m.sigma)):.1f}° stale={int(np.sum(m.stale))}"
        if len(m) and m.mag_disturbed is not None:
            extra += f" mag_disturbed={int(np.sum(m.mag_disturbed))}"
        return f"{key}  SegmentFrames T={len(m)} segments={','.join(m.segments)}{extra}"
    if isinstance(m, codec.Joints):
        return f"{key}  JointAngles T={len(m)} joints={','.join(m.joints)}"
    if isinstance(m, codec.Pose):
        lat = m.latency_ns / 1e6
        return (
            f"{key}  PoseFrame t={m.t_ns / 1e9:.3f} s {_pose_joints(m)} mode={m.mode} flags={m.flags} "
            f"model={m.model_id} latency={lat:.1f} ms"
        )
    if isinstance(m, codec.Event):
        return f"{key}  Event {codec.Event.Kind.Name(m.kind)}: {m.message}"
    if isinstance(m, codec.Status):
        counters = " ".join(f"{k}={v}" for k, v in sorted(m.counters.items()) if not k.startswith(("node.", "ble.")))
        return (
            f"{key}  Status {codec.Status.State.Name(m.state)} up {m.uptime_s:.0f} s errors={m.error_count} {counters}"
        )
    return f"{key}  {type(m).__name__}"


def bundle_view(keyexpr: str) -> tuple[str, str] | None:
    """For a per-sensor raw or orientation key expression (``.../imu/<sensor>/raw``, the sensor chunk a name or
    ``*``), the bundles' key expression and the sensor pattern, so that watching one sensor still works now that
    ingest and fusion put one bundle per subject; None for any other key expression.

    >>> bundle_view("mocap/demo/s01/imu/left_wrist/raw")
    ('mocap/demo/s01/imu/raw', 'left_wrist')
    """
    chunks = keyexpr.rstrip("/").split("/")
    if len(chunks) < 3 or chunks[-1] not in ("raw", "orientation") or chunks[-3] not in ("imu", "*", "**"):
        return None
    sensor = chunks[-2]
    if sensor != "*" and not _is_name(sensor):
        return None
    return "/".join([*chunks[:-2], chunks[-1]]), sensor


def _is_name(chunk: str) -> bool:
    from imocap.bus import keys

    try:
        keys.validate_name("sensor", chunk)
    except keys.BadKey:
        return False
    return True


def bundled_batches(key: str, payload: bytes, sensor: str) -> list[tuple[str, bytes]]:
    """The batches of a bundle on ``key`` whose sensor matches ``sensor`` (a name or ``*``), each with its
    per-sensor key and its payload as the bundle carries it; nothing for a message that is not a bundle or
    does not parse."""
    from imocap.bus import codec, keys

    p = keys.parse(key)
    if p is None or p.kind not in keys.BUNDLED:
        return []
    try:
        bundle = codec.DECODERS[keys.KIND[p.kind].message][1].FromString(payload)
    except Exception:  # noqa: BLE001 - protobuf's DecodeError: garbage shows nothing here
        return []
    return [(keys.batch_key(key, b.sensor), b.SerializeToString()) for b in bundle.batches if sensor in ("*", b.sensor)]


def full(key: str, payload: bytes) -> str:
    from google.protobuf.json_format import MessageToDict

    from imocap.bus import codec

    try:
        m = codec.decode_message(key, payload)
    except codec.CodecError as e:
        return json.dumps({"key": key, "error": str(e)})
    return json.dumps({"key": key, "message": MessageToDict(m, preserving_proto_field_name=True)})


def echo(
    keyexpr: str = typer.Argument(..., help="Key expression, e.g. 'mocap/**' or 'imocap/status/**'."),
    count: int = typer.Option(None, "--count", "-n", help="Stop after this many messages."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long."),
    as_json: bool = typer.Option(False, "--json", help="Print each whole message as one JSON line."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    config: str = typer.Option(None, "--config", "-c", help="json5 configuration file."),
) -> None:
    """Print live messages on KEYEXPR, decoded by key (like mosquitto_sub or ros2 topic echo).

    A per-sensor key such as 'mocap/demo/s01/imu/left_wrist/raw' (or '.../imu/*/orientation') also shows that
    sensor's batches out of the subject's bundles, which is how ingest and fusion publish them (docs/keys.md).

    Liveliness tokens under imocap/alive/** are shown as '+' (appeared) and '-' (gone).
    """
    import zenoh

    from imocap.bus.config import ConfigError, bus_config, load_document
    from imocap.bus.session import BusError, Stopped, open_session
    from imocap.cli._proc import setup_logging

    setup_logging()
    try:
        ke = zenoh.KeyExpr(keyexpr)
    except zenoh.ZError as e:
        raise CliError(f"'{keyexpr}' is not a key expression ({e}); e.g. 'mocap/**'") from None
    stop = threading.Event()
    n = [0]
    lock = threading.Lock()
    fmt = full if as_json else summary

    def out(line: str) -> None:
        with lock:
            if stop.is_set():
                return
            try:
                print(line, flush=True)
            except BrokenPipeError:
                stop.set()
                return
            n[0] += 1
            if count is not None and n[0] >= count:
                stop.set()

    def on_sample(s) -> None:
        key = str(s.key_expr)
        out(fmt(key, s.payload.to_bytes()))

    view = bundle_view(keyexpr)

    def on_bundle(s) -> None:
        for key, payload in bundled_batches(str(s.key_expr), s.payload.to_bytes(), view[1]):
            out(fmt(key, payload))

    def on_token(s) -> None:
        sign = "+" if s.kind == zenoh.SampleKind.PUT else "-"
        out(f"{s.key_expr}  alive {sign}")

    try:
        cfg = bus_config(load_document(config), router=router)
        deadline = None if seconds is None else time.monotonic() + seconds
        import signal

        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        session = open_session(cfg, stop=stop, who="echo")
    except (ConfigError, BusError) as e:
        raise CliError(str(e)) from None
    except Stopped:
        return
    try:
        session.declare_subscriber(ke, on_sample)
        if view is not None:  # one sensor's raw or orientations: also its batches in the subject's bundles
            session.declare_subscriber(view[0], on_bundle)
        if ke.intersects(zenoh.KeyExpr("imocap/alive/**")):
            session.liveliness().declare_subscriber(ke, on_token, history=True)
        print(f"echo: listening on {keyexpr} via {', '.join(cfg.connect)}", file=sys.stderr, flush=True)
        while not stop.wait(0.1):
            if deadline is not None and time.monotonic() >= deadline:
                break
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        session.close()


def health(
    service: str = typer.Argument(..., help="Service name, e.g. ingest."),
    instance: str = typer.Option("*", "--instance", help="Instance name (default: any)."),
    timeout: float = typer.Option(3.0, "--timeout", help="Seconds to wait for the router and the answer."),
    router: str = typer.Option(None, "--router", help="Router endpoint."),
) -> None:
    """Exit 0 if a liveliness token imocap/alive/SERVICE/INSTANCE exists (container healthchecks)."""
    from dataclasses import replace

    from imocap.bus import keys
    from imocap.bus.config import ConfigError, bus_config, load_document
    from imocap.bus.session import BusError, open_session

    try:
        cfg = replace(bus_config(load_document(None), router=router), open_timeout_s=timeout)
        key = keys.pattern("alive", service=service, instance=instance)
        session = open_session(cfg, who="health")
    except (ConfigError, BusError) as e:
        raise CliError(str(e)) from None
    try:
        found = [str(r.ok.key_expr) for r in session.liveliness().get(key, timeout=timeout) if r.ok is not None]
    finally:
        session.close()
    if not found:
        raise CliError(f"no live {service} (no token on {key})")
    for k in found:
        print(k)


def register(app: typer.Typer) -> None:
    app.command("echo")(echo)
    app.command("health")(health)
