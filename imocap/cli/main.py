"""The ``imocap`` command: one typer app, one module per subcommand group.

Each module in ``SUBCOMMANDS`` defines ``register(app: typer.Typer) -> None`` that adds its
commands (or a sub-typer). Modules are imported lazily only when registering, so a missing
optional dependency of one group (e.g. torch for ``train``) does not break the others.
"""

from __future__ import annotations

import importlib
import sys

import typer

from imocap.cli.errors import CliError

__all__ = ["CliError", "app", "main"]

#: Subcommand modules under imocap.cli, in the order they appear in ``imocap --help``.
SUBCOMMANDS: tuple[str, ...] = (
    "demo",
    "router",
    "certs",
    "acl",
    "ingest",
    "hubsim",
    "echo",
    "fusion",
    "fusion_serve",
    "anatomy",
    "anatomy_serve",
    "pose",
    "pipeline",
    "store",
    "dashboard",
    "importers",
    "synth",
    "calibrate",
    "data",
    "plot",
    "bench",
    "train",
    "limits",
)

app = typer.Typer(
    name="imocap",
    help="Sparse inertial motion capture: six body-worn sensors to full-body pose with uncertainty.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """imocap: ingest, fusion, anatomy, pose and store services on a Zenoh bus, plus offline tools.

    Run 'imocap demo' for a live demo, or 'imocap COMMAND --help' for one command.
    """


_registered: set[str] = set()


def _register_all() -> None:
    """Add every subcommand module's commands to ``app``, each module once: main() is called many times in one
    process (the tests), and registering again added the commands again, so each call built a larger app
    (the 200th call of a usage error took seconds of CPU instead of 0.1 s)."""
    for name in SUBCOMMANDS:
        if name in _registered:
            continue
        module = importlib.import_module(f"imocap.cli.{name}")
        module.register(app)
        _registered.add(name)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``imocap`` console script. Returns the exit status."""
    _register_all()
    try:
        rv = app(args=argv, standalone_mode=False)
    except CliError as e:
        typer.secho(f"imocap: {e}", err=True, fg=typer.colors.RED)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        typer.secho("imocap: aborted", err=True)
        return 130
    except KeyboardInterrupt:
        return 130
    except typer.TyperException as e:  # usage errors (bad option, missing argument)
        show = getattr(e, "show", None)
        if show is None:
            raise
        show()
        return getattr(e, "exit_code", 2)
    # without standalone mode click returns a typer.Exit's code instead of raising it
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
