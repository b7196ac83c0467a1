"""Reading the cell's YAML files with messages that name the file, the field and the problem.

Every loader of the project (cell, model library, scenes) reads through ``Section``, so a
bad file always fails the same way: ``ConfigError("<file>: <field path>: <problem>")``,
never a traceback from deep inside the code that used the value. Keys a section does not
know are refused too (a misspelt ``max_rnage`` would otherwise be ignored silently).
"""

import math
from pathlib import Path

import yaml

#: libyaml's safe loader where PyYAML was built with it (ten times faster), else PyYAML's.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_MISSING = object()


def share_file(package: str, module_file: str, *parts: str) -> Path:
    """A data file of ``package``: from its installed share folder, else from its source tree.

    Parameters
    ----------
    package : str
        The ROS package (``april_description``).
    module_file : str
        ``__file__`` of a module directly in the package's Python package, to find the
        source tree when the package is not installed (tests run from a checkout).
    *parts : str
        The path under the share folder (``"config", "cell.yaml"``).
    """
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory(package), *parts)
        if installed.exists():
            return installed
    except (ImportError, LookupError, OSError):  # not installed, or no ament index set up
        pass
    return Path(module_file).resolve().parents[1].joinpath(*parts)


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and the field."""


def load_yaml(path) -> "Section":
    """Read a YAML file whose top level is a mapping.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    Section
        The top-level mapping, ready to be read field by field.

    Raises
    ------
    ConfigError
        The file is missing or unreadable, is not YAML, or its top level is not a mapping.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror or error}") from None
    try:
        data = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error)
        raise ConfigError(f"{path}: {where}not valid YAML: {problem}") from None
    return Section(data, str(path), "")


class Section:
    """One mapping of a YAML file, read field by field with checks.

    Parameters
    ----------
    data : object
        The parsed YAML value; anything but a mapping is refused.
    file : str
        The file it came from, for messages.
    where : str
        Its field path in the file (``"sensors.rf"``), ``""`` for the top level.
    """

    def __init__(self, data, file: str, where: str):
        self.file = file
        self.where = where
        if data is None:
            data = {}
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {value_kind(data)}")
        self.data = data
        self._read: set = set()

    # -- messages --------------------------------------------------------------------------
    def path(self, key=None) -> str:
        """The field path of ``key`` in this section (the section's own without a key)."""
        if key is None:
            return self.where or "(top level)"
        return f"{self.where}.{key}" if self.where else str(key)

    def fail(self, problem: str, key=None):
        """Raise ConfigError for ``key`` of this section (or the section itself)."""
        raise ConfigError(f"{self.file}: {self.path(key)}: {problem}")

    # -- fields ----------------------------------------------------------------------------
    def has(self, key) -> bool:
        return key in self.data

    def keys(self) -> list:
        return list(self.data)

    def raw(self, key, default=_MISSING):
        """The value of ``key`` as parsed; a missing key without default is an error."""
        self._read.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            self.fail("missing", key)
        return default

    def section(self, key, default=_MISSING) -> "Section":
        """The mapping under ``key`` (``{}`` if missing and ``default`` is ``{}``)."""
        return Section(self.raw(key, default), self.file, self.path(key))

    def number(self, key, default=_MISSING, low=None, high=None, low_open=False) -> float:
        """A finite real number, optionally within ``[low, high]`` (``(low, high]``).

        Degrees may be written as ``deg(90)`` in a string, for angles.
        """
        return self.check_number(self.raw(key, default), key, low, high, low_open)

    def check_number(self, value, key, low=None, high=None, low_open=False) -> float:
        """Check one value read under ``key`` as ``number`` does; returns it as float."""
        if isinstance(value, str) and value.startswith("deg(") and value.endswith(")"):
            try:
                value = math.radians(float(value[4:-1]))
            except ValueError:
                self.fail(f"cannot read {value!r} as deg(<number>)", key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"expected a number, got {value_kind(value)}", key)
        value = float(value)
        if not math.isfinite(value):
            self.fail(f"expected a finite number, got {value}", key)
        if low is not None and (value < low or (low_open and value == low)):
            bound = f"> {low}" if low_open else f">= {low}"
            self.fail(f"must be {bound}, got {value}", key)
        if high is not None and value > high:
            self.fail(f"must be <= {high}, got {value}", key)
        return value

    def integer(self, key, default=_MISSING, low=None, high=None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"expected an integer, got {value_kind(value)}", key)
        if (low is not None and value < low) or (high is not None and value > high):
            self.fail(f"must be in [{low}, {high}], got {value}", key)
        return value

    def vector(self, key, size: int, default=_MISSING, low=None, high=None) -> list:
        """A list of ``size`` finite numbers."""
        return self.check_vector(self.raw(key, default), key, size, low, high)

    def check_vector(self, value, key, size: int, low=None, high=None) -> list:
        """Check one value read under ``key`` as ``vector`` does."""
        if not isinstance(value, (list, tuple)) or len(value) != size:
            self.fail(f"expected a list of {size} numbers, got {value_kind(value)}", key)
        return [self.check_number(v, f"{key}[{i}]", low, high) for i, v in enumerate(value)]

    def sequence(self, key, default=_MISSING) -> list:
        value = self.raw(key, default)
        if not isinstance(value, (list, tuple)):
            self.fail(f"expected a list, got {value_kind(value)}", key)
        return list(value)

    def string(self, key, default=_MISSING, choices=None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            self.fail(f"expected a non-empty string, got {value_kind(value)}", key)
        if choices is not None and value not in choices:
            self.fail(f"unknown value {value!r} (known: {', '.join(sorted(choices))})", key)
        return value

    def boolean(self, key, default=_MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {value_kind(value)}", key)
        return value

    def finish(self) -> None:
        """Refuse the keys no reader asked for: they are typos or unsupported fields."""
        unknown = [str(k) for k in self.data if k not in self._read]
        if unknown:
            self.fail(f"unknown field(s): {', '.join(sorted(unknown))}")


def value_kind(value) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        return f"the string {value!r}"
    return f"{type(value).__name__} {value!r}"
