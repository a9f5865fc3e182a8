"""``imocap fusion serve``: the live fusion service on the bus (a replica of a sharded set).

Attaches the ``serve`` command to the ``imocap fusion`` group of :mod:`imocap.cli.fusion` (which
holds the offline ``run``); listed after ``fusion`` in SUBCOMMANDS so the group exists first.
"""

from __future__ import annotations

import typer

from imocap.cli.errors import CliError


def serve(
    shard: str = typer.Option(
        None, "--shard", help="Replica i of n, 'i/n' (default IMOCAP_FUSION_SHARD or 0/1: every sensor)."
    ),
    subjects: str = typer.Option(
        None, "--subjects", help="Subjects to subscribe, comma-separated '<site>/<person>' patterns (default '*/*')."
    ),
    filter: str = typer.Option(None, "--filter", "-f", help="ekf2 (adaptive, default) or ekf1 (thesis baseline)."),
    params: str = typer.Option(None, "--params", help="JSON file of filter parameters to change (docs/fusion.md)."),
    calibration: str = typer.Option(
        None, "--calibration", help="Triad calibration JSON, applied to raw batches ingest did not calibrate."
    ),
    rate_hz: float = typer.Option(
        None, "--rate-hz", help="Nominal sample rate of every sensor, Hz (default: from each stream's time steps)."
    ),
    state_dir: str = typer.Option(
        None,
        "--state-dir",
        help="Folder of per-sensor checkpoints (default ~/.local/state/imocap/fusion; 'none': no resume).",
    ),
    resume_max_age: float = typer.Option(
        None, "--resume-max-age", help="Resume no saved state older than this, s (default 60)."
    ),
    resume_max_gap: float = typer.Option(
        None, "--resume-max-gap", help="…nor one this much hub time before the next sample, s (default 5)."
    ),
    checkpoint_period: float = typer.Option(
        None, "--checkpoint-period", help="Save changed states this often, s (default 1; also at SIGTERM)."
    ),
    batch_wait_ms: float = typer.Option(
        None, "--batch-wait-ms", help="Wait this long for the other sensors' messages of a tick, ms (default 2)."
    ),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with 'bus' and 'fusion' sections."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    instance: str = typer.Option(None, "--instance", help="Instance name (default IMOCAP_INSTANCE or host-pid)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Fuse raw samples into orientations: mocap/<subject>/imu/<sensor>/raw → .../orientation.

    All sensors of this replica run batched in one filter step; several replicas split the sensors
    by a stable hash of subject/sensor (--shard 0/2, --shard 1/2). States are saved per sensor about
    once a second and at SIGTERM; a restarted replica resumes from them when they are recent.
    """

    from imocap.bus.config import ConfigError, bus_config, config_path, read_file
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging
    from services.fusion.config import load_fusion_config
    from services.fusion.service import Fusion

    setup_logging(verbose)
    try:
        path = config_path(config)
        doc = read_file(path)
        bus = bus_config(doc, router=router)
        cfg = load_fusion_config(
            doc,
            shard=shard,
            subjects=subjects,
            filter=filter,
            params=params,
            calibration=calibration,
            rate_hz=rate_hz,
            state_dir=state_dir,
            resume_max_age_s=resume_max_age,
            resume_max_gap_s=resume_max_gap,
            checkpoint_period_s=checkpoint_period,
            batch_wait_ms=batch_wait_ms,
            source_file=path,
        )
        Fusion(cfg, bus, instance=instance).run(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e).removeprefix("fusion: ")) from None
    except Stopped:
        return


def register(app: typer.Typer) -> None:
    from imocap.cli.fusion import fusion_app

    fusion_app.command("serve")(serve)
