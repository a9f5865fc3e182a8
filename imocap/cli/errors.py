"""The CLI's user-facing error type."""


class CliError(Exception):
    """An error whose message tells the user what to fix; printed in one line, exit status 2."""
