"""The project's DDS environment, read from ``config/ros.env`` (its one source of truth).

The Makefile includes the same file; tests and the ``april`` command read it here.
"""

import os
from pathlib import Path

#: The file, found relative to this (editable) checkout; APRIL_ROS_ENV overrides.
ROS_ENV_FILE = Path(
    os.environ.get("APRIL_ROS_ENV", Path(__file__).resolve().parents[3] / "config" / "ros.env")
)

#: Settings that are enforced, not defaults: traffic never leaves loopback.
ENFORCED = ("ROS_AUTOMATIC_DISCOVERY_RANGE",)


def load(path: Path = ROS_ENV_FILE) -> dict[str, str]:
    """Parse ``KEY=VALUE`` lines (``#`` comments, blank lines allowed).

    Raises
    ------
    ValueError
        If a line is not of that form, naming the file and line.
    """
    settings = {}
    for number, raw in enumerate(Path(path).read_text().splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep or not key.strip().isidentifier():
            raise ValueError(f"{path}:{number}: expected KEY=VALUE, got {raw!r}")
        settings[key.strip()] = value.strip()
    return settings


def apply(environ=os.environ, path: Path = ROS_ENV_FILE) -> dict[str, str]:
    """Put the settings into ``environ``: enforced keys always, the others where unset.

    Returns the settings read.
    """
    settings = load(path)
    for key, value in settings.items():
        if key in ENFORCED:
            environ[key] = value
        else:
            environ.setdefault(key, value)
    return settings
