"""Running ``imocap`` subcommands as child processes, and the logging of long-running commands.

``command_argv("router", "--listen", ...)`` is the argv of ``imocap router ...`` run by this same
interpreter (``python -m imocap.cli._proc``), so the demo and the tests never depend on the console
script being on PATH. The module also makes sure the bus commands are registered.
"""

from __future__ import annotations

import logging
import signal
import subprocess
import sys

#: CLI modules of the bus and ingest commands (registered here if the main registry lacks them).
BUS_MODULES = ("router", "echo", "ingest", "hubsim", "demo")


def command_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "imocap.cli._proc", *map(str, args)]


def stop_process(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    """SIGTERM a child, wait up to ``timeout`` s, then SIGKILL it. Returns its exit status."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def setup_logging(verbose: bool = False) -> None:
    """One line per message on stderr (``name: message`` comes from the messages themselves)."""
    root = logging.getLogger()
    if not root.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        root.addHandler(h)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)


#: command → module for the commands above; a child runs only its own module (so that an import
#: problem elsewhere in the CLI cannot stop the router or the ingest).
COMMAND_MODULE = {
    "router": "router",
    "echo": "echo",
    "health": "echo",
    "ingest": "ingest",
    "hub-sim": "hubsim",
    "demo": "demo",
}


def main(argv: list[str] | None = None) -> int:
    import importlib

    from imocap.cli import main as cli

    argv = list(sys.argv[1:] if argv is None else argv)
    module = COMMAND_MODULE.get(argv[0]) if argv else None
    if module is None:  # any other command (later services): the full CLI, with ours registered
        missing = tuple(m for m in BUS_MODULES if m not in cli.SUBCOMMANDS)
        if missing:
            cli.SUBCOMMANDS = (*cli.SUBCOMMANDS, *missing)
        return cli.main(argv)
    import typer

    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.callback()(lambda: None)
    importlib.import_module(f"imocap.cli.{module}").register(app)
    try:
        rv = app(args=argv, standalone_mode=False)
    except cli.CliError as e:
        print(f"imocap: {e}", file=sys.stderr, flush=True)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # click usage errors
        import click

        if isinstance(e, click.ClickException):
            e.show()
            return e.exit_code
        raise
    return rv if isinstance(rv, int) else 0  # a typer.Exit's code (returned, not raised, without standalone mode)


if __name__ == "__main__":
    sys.exit(main())
