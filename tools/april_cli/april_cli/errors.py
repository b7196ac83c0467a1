"""The one error type the ``april`` command reports as a one-line message."""


class CliError(Exception):
    """Bad input or an unmet precondition, reported as ``april: error: <message>``."""
