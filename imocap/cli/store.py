"""``imocap store serve|history|info``, ``imocap replay`` and ``imocap export``: the archive and its files.

The service lives in services/store; the file format (MCAP) in imocap/core/store; the exports in
imocap/core/store/export.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from imocap.cli.errors import CliError

store_app = typer.Typer(
    help="The archive: every mocap/** message into MCAP files (one per subject session), history queries.",
    no_args_is_help=True,
)


@store_app.command("serve")
def serve(
    dir: str = typer.Option(
        None, "--dir", "-d", help="Recordings folder (default IMOCAP_STORE_DIR or ~/.local/share/imocap/recordings)."
    ),
    keys: str = typer.Option(None, "--keys", help="Key expressions to archive, comma-separated (default 'mocap/**')."),
    flush_s: float = typer.Option(
        None, "--flush-s", help="Write the open chunk at least this often, s (default 0.5): the loss bound of a crash."
    ),
    fsync: bool = typer.Option(
        None, "--fsync/--no-fsync", help="Also fsync at each flush, surviving power loss (default on)."
    ),
    max_file_mb: float = typer.Option(None, "--max-file-mb", help="Rotate a file past this size, MB (default 256)."),
    max_file_s: float = typer.Option(None, "--max-file-s", help="Rotate a file past this duration, s (default 600)."),
    session_gap_s: float = typer.Option(
        None, "--session-gap-s", help="A subject silent this long ends its session file, s (default 60)."
    ),
    skeleton_hz: float = typer.Option(
        None,
        "--skeleton-hz",
        help="Rate of the Foxglove skeleton channel (FrameTransforms from the poses), Hz (default 20; 0: off).",
    ),
    retention_days: float = typer.Option(
        None, "--retention-days", help="Remove recordings last written this long ago, checked each minute (0: keep)."
    ),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with 'bus' and 'store' sections."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    instance: str = typer.Option(None, "--instance", help="Instance name (default IMOCAP_INSTANCE or host-pid)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Archive the bus into MCAP files: <dir>/<site>/<person>/<session>-<part>.mcap.

    Lossless subscription (publishers' caches fill what the store missed while it was down), protobuf
    schemas embedded (Foxglove opens the files), log time = hub time, publish time = receive time.
    A kill -9 loses at most the last --flush-s of messages not still in a publisher's cache; a
    truncated file is recovered at the next start. A full or unwritable disk is reported on
    imocap/status/store/* and writing resumes when it allows. Serves mocap/<site>/<person>/history.
    """
    from imocap.bus.config import ConfigError, bus_config, config_path, read_file
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging
    from services.store.config import load_store_config
    from services.store.service import Store, StoreBusy

    setup_logging(verbose)
    try:
        path = config_path(config)
        doc = read_file(path)
        bus = bus_config(doc, router=router)
        cfg = load_store_config(
            doc,
            dir=dir,
            keys=keys,
            flush_s=flush_s,
            fsync=fsync,
            max_file_mb=max_file_mb,
            max_file_s=max_file_s,
            session_gap_s=session_gap_s,
            skeleton_hz=skeleton_hz,
            retention_days=retention_days,
            source_file=path,
        )
        Store(cfg, bus, instance=instance).run(seconds)
    except (ConfigError, BusError, StoreBusy) as e:
        raise CliError(str(e).removeprefix("store: ")) from None
    except Stopped:
        return


@store_app.command("history")
def history(
    subject: str = typer.Argument(..., help="Subject '<site>/<person>', e.g. demo/s01."),
    from_ns: int = typer.Option(None, "--from", help="Log time (hub time, ns) ≥ this."),
    to_ns: int = typer.Option(None, "--to", help="Log time (hub time, ns) < this."),
    keys_: str = typer.Option(None, "--keys", help="Only topics matching this key expression."),
    limit: int = typer.Option(None, "--limit", help="At most this many messages (the store caps it)."),
    sessions: bool = typer.Option(False, "--sessions", help="List the subject's recorded files instead."),
    decode: bool = typer.Option(False, "--decode", help="Print each message decoded (else one summary line each)."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    timeout: float = typer.Option(10.0, "--timeout", help="Wait this long for the store's answer, s."),
) -> None:
    """Ask the store for a subject's stored messages (time order) or its list of sessions."""
    from imocap.bus import keys
    from imocap.bus.config import ConfigError, bus_config
    from imocap.bus.session import BusError, open_session
    from services.store.history import query_history

    try:
        keys.validate_subject(subject)
        session = open_session(bus_config({}, router=router), who="store-history")
    except (keys.BadKey, ConfigError, BusError) as e:
        raise CliError(str(e)) from None
    try:
        rep = query_history(
            session,
            subject,
            from_ns=from_ns,
            to_ns=to_ns,
            keyexpr=keys_,
            limit=limit,
            list_sessions=sessions,
            timeout=timeout,
        )
    finally:
        session.close()
    if rep.errors:
        raise CliError("; ".join(rep.errors))
    if sessions:
        if rep.sessions is None:
            raise CliError(f"no store answered for {subject} within {timeout:g} s; is 'imocap store serve' up?")
        typer.echo(json.dumps(rep.sessions, indent=1))
        return
    if decode:
        from google.protobuf import text_format

        from imocap.bus.codec import decode_message
    for it in rep.items:
        if decode:
            text = text_format.MessageToString(decode_message(it.topic, it.data), as_one_line=True)
            typer.echo(f"{it.log_time} {it.topic} {text}")
        else:
            typer.echo(f"{it.log_time} {it.publish_time} {it.topic} {len(it.data)} B")
    if rep.more:
        typer.echo(f"# more: ask again with --from {rep.more['next_from']} (skip {rep.more['skip']})", err=True)


def _files_request(request: dict, dir: str | None, config: str | None, timeout: float) -> None:
    """Carry out an erasure or a pruning on the store's folder (through the store when one runs there), and
    print what was removed."""
    from imocap.bus.config import ConfigError, config_path, read_file
    from imocap.core.store.erasure import carry_out
    from services.store.config import load_store_config

    try:
        path = config_path(config)
        cfg = load_store_config(read_file(path), dir=dir, source_file=path)
        removal = carry_out(cfg.dir, request, timeout)
    except (ConfigError, ValueError, RuntimeError, OSError) as e:
        raise CliError(str(e)) from None
    for line in removal.lines():
        typer.echo(line)


#: The options 'delete' and 'prune' share (one OptionInfo may serve several commands).
_DIR = typer.Option(
    None, "--dir", "-d", help="Recordings folder (default IMOCAP_STORE_DIR or ~/.local/share/imocap/recordings)."
)
_CONFIG = typer.Option(None, "--config", "-c", help="json5 file with a 'store' section.")
_TIMEOUT = typer.Option(10.0, "--timeout", help="Wait this long for a running store to do it, s.")


@store_app.command("delete")
def delete(
    subject: str = typer.Option(..., "--subject", help="The person to erase, '<site>/<person>'."),
    dir: str = _DIR,
    config: str = _CONFIG,
    timeout: float = _TIMEOUT,
) -> None:
    """Right to erasure: remove every recording of a person (all sessions) and say what was removed.

    With a store running on the folder, the store does it (it also drops the person's open file and what it
    holds in memory: history answers nothing of them afterwards); else it is done here. Messages the person's
    devices send afterwards are a new recording: stop their ingest first. Run it where the folder is
    (kubectl exec imocap-store-0 -- imocap store delete --subject SITE/PERSON).
    """
    from imocap.bus import keys

    try:
        keys.validate_subject(subject)
    except keys.BadKey as e:
        raise CliError(str(e)) from None
    _files_request({"erase": subject}, dir, config, timeout)


@store_app.command("prune")
def prune(
    older_than_days: float = typer.Option(..., "--older-than-days", help="Remove recordings last written before."),
    dir: str = _DIR,
    config: str = _CONFIG,
    timeout: float = _TIMEOUT,
) -> None:
    """Retention: remove the recordings last written more than N days ago (a store's open files stay).

    A store with store.retention_days (or IMOCAP_STORE_RETENTION_DAYS) set does this by itself once a minute.
    """
    if not older_than_days > 0:
        raise CliError(f"--older-than-days must be > 0 (got {older_than_days:g})")
    _files_request({"prune_s": older_than_days * 86400.0}, dir, config, timeout)


@store_app.command("bridge")
def bridge(
    keys_: str = typer.Option("mocap/**", "--keys", help="Key expressions to show, comma-separated."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address the WebSocket server listens on."),
    port: int = typer.Option(8765, "--port", help="WebSocket port (Foxglove's default 8765)."),
    skeleton_hz: float = typer.Option(20.0, "--skeleton-hz", help="Rate of the skeleton channel, Hz (0: none)."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Live view in Foxglove: chosen mocap/** keys on a Foxglove WebSocket server (needs foxglove-sdk).

    In Foxglove: Open connection → Foxglove WebSocket → ws://HOST:PORT. Every key is a channel with its
    protobuf schema; foxglove/<site>/<person>/skeleton shows the body in the 3D panel. For watching only:
    it recovers nothing (the store is what keeps everything).
    """
    import signal
    import threading

    from imocap.bus.config import ConfigError, bus_config
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging
    from services.store.bridge import Bridge, BridgeError

    setup_logging(verbose)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        ks = [k.strip() for k in keys_.split(",") if k.strip()]
        Bridge(bus_config({}, router=router), ks, host=host, port=port, skeleton_hz=skeleton_hz).run(stop, seconds)
    except (ConfigError, BusError, BridgeError) as e:
        raise CliError(str(e).removeprefix("bridge: ")) from None
    except Stopped:
        return
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


@store_app.command("info")
def info(
    files: list[Path] = typer.Argument(..., help="MCAP recordings."),
) -> None:
    """Summary of recordings: time span, messages per topic, metadata; says whether a file needs recovery."""
    from imocap.core.store.mcap_file import file_metadata, file_summary, is_complete, scan

    for f in files:
        if not f.is_file():
            raise CliError(f"{f}: no such file")
        if not is_complete(f):
            r = scan(f)
            typer.echo(
                f"{f}: incomplete ({r.message_count} message(s) read before: {r.error or 'no summary'}); "
                "'imocap store serve' recovers it at start, or 'imocap store recover FILE'"
            )
            continue
        s = file_summary(f)
        span = (s["end_ns"] - s["start_ns"]) / 1e9
        typer.echo(f"{f}: {s['messages']} message(s), {span:.1f} s, {len(s['topics'])} topic(s)")
        for t in s["topics"]:
            typer.echo(f"  {t}")
        for name, md in file_metadata(f).items():
            typer.echo(f"  [{name}] " + ", ".join(f"{k}={v}" for k, v in md.items()))


@store_app.command("recover")
def recover_cmd(
    files: list[Path] = typer.Argument(..., help="MCAP recordings left incomplete (by a crash or a full disk)."),
) -> None:
    """Rewrite what reads of an incomplete recording into a valid file in its place (not while a store writes it)."""
    from imocap.core.store.mcap_file import is_complete, recover

    for f in files:
        if not f.is_file():
            raise CliError(f"{f}: no such file")
        if is_complete(f):
            typer.echo(f"{f}: complete, nothing to do")
            continue
        try:
            r = recover(f)
        except OSError as e:
            raise CliError(f"{f}: cannot write the recovered file: {e.strerror or e}") from None
        typer.echo(f"{f}: recovered {r.messages} message(s), dropped {r.dropped_bytes} byte(s) ({r.error})")


def replay(
    file: Path = typer.Argument(..., help="MCAP recording (from 'imocap store serve')."),
    speed: float = typer.Option(1.0, "--speed", help="Playback speed: 1 = original timing, 2 = twice as fast."),
    fast: bool = typer.Option(False, "--fast", help="As fast as the consumers take it (lossless, blocking)."),
    keys_: str = typer.Option(
        None, "--keys", help="Only topics matching this key expression (e.g. 'mocap/**/raw' to reprocess)."
    ),
    subject: str = typer.Option(
        None, "--as-subject", help="Publish under this subject id instead of the recorded one."
    ),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Republish a recording on the bus with its original timing (log time = hub time).

    A raw-only selection (--keys 'mocap/**/raw') with fusion, anatomy and pose running reprocesses it
    with the current models. Lossless publishers: a consumer that joins late gets their cache.
    """
    from imocap.bus.config import ConfigError, bus_config
    from imocap.bus.session import BusError
    from imocap.cli._proc import setup_logging
    from services.store.replay import ReplayError, replay_file

    setup_logging(verbose)
    if not file.is_file():
        raise CliError(f"{file}: no such file")
    if not fast and not speed > 0:
        raise CliError(f"--speed must be > 0 (got {speed:g}); use --fast for as fast as possible")
    try:
        bus = bus_config({}, router=router)
        n = replay_file(file, bus, speed=None if fast else speed, keyexpr=keys_, as_subject=subject)
    except (ConfigError, BusError, ReplayError) as e:
        raise CliError(str(e)) from None
    typer.echo(f"replay: {n} message(s) published from {file}")


def export(
    file: Path = typer.Argument(..., help="MCAP recording (from 'imocap store serve')."),
    format: str = typer.Option("csv", "--format", "-f", help="csv (joint angles with σ), bvh (animation) or mot."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (one file per subject)."),
    subject: str = typer.Option(None, "--subject", help="Only this subject (default: every subject in the file)."),
) -> None:
    """Export a recording's poses: CSV of joint angles with σ (rad, named columns), BVH, OpenSim .mot.

    CSV: one row per pose frame; t_s (hub time) and, per SMPL joint and exp-map component, the angle
    and its total σ = √(σ_aleatoric² + σ_epistemic²), in rad. BVH: the SMPL body model animated.
    mot: OpenSim motion file of joint angles in degrees (see services/store/README.md).
    """
    from imocap.core.store.export import ExportError
    from services.store.export import export_file

    if format not in ("csv", "bvh", "mot"):
        raise CliError(f"--format {format!r}: choose csv, bvh or mot")
    if not file.is_file():
        raise CliError(f"{file}: no such file")
    try:
        written = export_file(file, format, out, subject=subject)
    except ExportError as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"cannot write into {out}: {e.strerror or e}") from None
    for p, n in written:
        typer.echo(f"export: {p} ({n} frame(s))")


def bench_store(
    subjects: str = typer.Option("50", "--subjects", help="Comma-separated subject counts, one run each."),
    seconds: float = typer.Option(30.0, "--seconds", help="Publishing time per run, s."),
    procs: int = typer.Option(2, "--procs", help="Publisher processes sharing the subjects."),
    cache: int = typer.Option(300, "--cache", help="Cache of each lossless publisher, messages."),
    fsync: bool = typer.Option(True, "--fsync/--no-fsync", help="The store fsyncs at each flush (its default)."),
) -> None:
    """Store throughput with zero loss: N subjects' load (raw + orientation 6 × 100 Hz in 10-sample batches,
    segments, joints, pose 60 Hz), messages/s, MB/s, the store's CPU, loss and catch-up time."""
    from imocap.bench import store as bs

    try:
        counts = [int(x) for x in subjects.split(",") if x.strip()]
    except ValueError:
        raise CliError(f"--subjects {subjects!r}: give whole numbers separated by commas, e.g. 10,50,100") from None
    if not counts or min(counts) < 1 or seconds <= 0 or procs < 1 or cache < 1:
        raise CliError("--subjects, --procs and --cache must be ≥ 1 and --seconds > 0")
    try:
        bs.main(counts, seconds, procs, cache, fsync)
    except RuntimeError as e:
        raise CliError(str(e)) from None


def register(app: typer.Typer) -> None:
    from imocap.cli.bench import bench_app

    bench_app.command("store")(bench_store)
    app.add_typer(store_app, name="store")
    app.command("replay")(replay)
    app.command("export")(export)
