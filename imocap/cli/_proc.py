"""Running ``imocap`` subcommands as child processes, and the logging of long-running commands.

``command_argv("router", "--listen", ...)`` is the argv of ``imocap router ...`` run by this same
interpreter (``python -m imocap.cli._proc``), so the demo and the tests never depend on the console
script being on PATH. The module also makes sure the bus commands are registered.
"""

from __future__ import annotations

import logging
import sys

#: CLI modules of the bus and ingest commands (registered here if the main registry lacks them).
BUS_MODULES = ("router", "echo", "ingest", "hubsim", "demo")


def command_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "imocap.cli._proc", *map(str, args)]


def setup_logging(verbose: bool = False) -> None:
    """One line per message on stderr (``name: message`` comes from the messages themselves)."""
    root = logging.getLogger()
    if not root.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        root.addHandler(h)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)


def main(argv: list[str] | None = None) -> int:
    from imocap.cli import main as cli

    missing = tuple(m for m in BUS_MODULES if m not in cli.SUBCOMMANDS)
    if missing:
        cli.SUBCOMMANDS = (*cli.SUBCOMMANDS, *missing)
    return cli.main(list(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
