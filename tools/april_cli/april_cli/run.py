"""``april run PKG EXE [args]``: what ``ros2 run`` does.

The executable is ``<prefix>/lib/<PKG>/<EXE>``, the prefix found in the ament index
(AMENT_PREFIX_PATH), exactly where ``ros2 run`` looks.
"""

import os
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from april_cli.errors import CliError


def executables(package: str) -> list[str]:
    """The executables ``ros2 run`` would find for ``package``, sorted.

    Raises
    ------
    CliError
        If the package is not in the ament index.
    """
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError):
        raise CliError(f"package '{package}' not found (is the workspace sourced?)") from None
    folder = Path(prefix, "lib", package)
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.is_file() and os.access(p, os.X_OK))


def resolve(package: str, executable: str) -> Path:
    """The path of ``executable`` of ``package``.

    Raises
    ------
    CliError
        If the package is unknown or has no such executable (the message lists those it has).
    """
    found = executables(package)
    if executable not in found:
        listing = ", ".join(found) if found else "none"
        raise CliError(
            f"no executable '{executable}' in package '{package}' (it has: {listing})"
        )
    return Path(get_package_prefix(package), "lib", package, executable)


def run(package: str, executable: str, args: list[str]) -> None:
    """Replace this process with the executable, as ``ros2 run`` does."""
    path = resolve(package, executable)
    os.execv(path, [str(path), *args])
