"""Rewrite the build machine's include folders in the ROS wheels' CMake exports.

The exported CMake targets of every message package in the PyPI wheels
(``share/*/cmake/*rosidl_generator_pyExport.cmake``) name include folders of
the machine the wheels were built on. CMake refuses a target whose include
folder does not exist, so building our own interfaces fails. This rewrites
those two folders to this interpreter's, in the venv only. Idempotent.

Usage: ``python scripts/fix_wheel_includes.py PREFIX``
"""

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_MACHINE_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_MACHINE_NUMPY_INCLUDE = (
    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
)


def fix(prefix: Path) -> int:
    """Rewrite the exports under ``prefix/share``; return the number of files changed."""
    replacements = {
        BUILD_MACHINE_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
        BUILD_MACHINE_NUMPY_INCLUDE: numpy.get_include(),
    }
    changed = 0
    for path in sorted((prefix / "share").glob("*/cmake/*rosidl_generator_pyExport.cmake")):
        text = path.read_text()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not Path(argv[1], "share").is_dir():
        print("usage: fix_wheel_includes.py PREFIX  (PREFIX/share must exist)", file=sys.stderr)
        return 2
    changed = fix(Path(argv[1]))
    print(f"fix_wheel_includes: rewrote include paths in {changed} CMake export files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
