"""Node parameters as tables: each parameter's default, range and meaning, written once.

Pure Python. A node's parameters are a table ``{name: Parameter}`` that lives beside the
pure settings it configures (april_sensing.planning, april_control.compliance, ...): the
settings take their defaults from it, the node declares it with descriptors
(april_ros.parameters.declare_table, so that ``ros2 param describe`` explains each), and
the node's docstring and the docs list it from it (``describe``, ``markdown``).
"""

from dataclasses import dataclass

#: The kinds of value a parameter holds, by the type of its default.
KIND_NAMES = {bool: "bool", int: "integer", float: "double", str: "string",
              tuple: "double[]"}


@dataclass(frozen=True)
class Parameter:
    """One read-only node parameter.

    Attributes
    ----------
    default : bool, int, float, str or tuple of float
        Its value unless given; its type is the parameter's.
    description : str
        What it is, with its unit ("Speed of the guarded approach, m/s").
    low, high : float or int, optional
        Its range, both ends included (numbers only).
    choices : tuple of str
        The values a string may take (empty: any).
    constraints : str
        What else a value must be, in words ("6 values > 0").
    """

    default: object
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    constraints: str = ""

    def __post_init__(self):
        if type(self.default) not in KIND_NAMES:
            known = ", ".join(sorted(t.__name__ for t in KIND_NAMES))
            raise TypeError(f"a parameter's default is one of {known}, not "
                            f"{type(self.default).__name__}")
        if (self.low is None) != (self.high is None):
            raise ValueError("a parameter's range needs both ends")
        if self.low is not None and not self.low <= self.default <= self.high:
            raise ValueError(f"default {self.default} out of its range [{self.low}, "
                             f"{self.high}]")
        if self.choices and self.default not in self.choices:
            raise ValueError(f"default {self.default!r} not among {self.choices}")

    @property
    def kind(self) -> str:
        """``double``, ``integer``, ``string``, ``bool`` or ``double[]``."""
        return KIND_NAMES[type(self.default)]

    @property
    def limits(self) -> str:
        """Its range or choices in words (empty when it has neither)."""
        if self.low is not None:
            return f"{_number(self.low)} to {_number(self.high)}"
        if self.choices:
            return "one of " + ", ".join(self.choices)
        return self.constraints


def defaults(table: dict) -> dict:
    """``{name: default}`` of a table."""
    return {name: p.default for name, p in table.items()}


def check_choices(table: dict, values: dict) -> None:
    """Refuse a string value that is not among its parameter's choices.

    Raises
    ------
    ValueError
        ``parameter <name>: <value> is not one of ...``.
    """
    for name, p in table.items():
        if p.choices and name in values and values[name] not in p.choices:
            raise ValueError(f"parameter {name}: {values[name]!r} is not one of "
                             f"{', '.join(p.choices)}")


def describe(table: dict, indent: str = "    ") -> str:
    """The table as a docstring's lines: ``name (kind, limits): description``."""
    out = []
    for name, p in table.items():
        limits = f", {p.limits}" if p.limits else ""
        out.append(f"{indent}{name} ({p.kind}{limits}; default {_shown(p.default)}): "
                   f"{p.description}")
    return "\n".join(out)


def markdown(table: dict) -> str:
    """The table as a Markdown table (name, default, range, description), for the docs."""
    out = ["| parameter | default | range | what it is |", "|---|---|---|---|"]
    for name, p in table.items():
        out.append(f"| `{name}` | {_shown(p.default)} | {p.limits} | {p.description} |")
    return "\n".join(out)


def _number(value) -> str:
    """An integer as it is, a float as ``%g``."""
    return str(value) if isinstance(value, int) else f"{value:g}"


def _shown(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).lower() if isinstance(value, bool) else str(value)


def documented(table: dict, indent: str = " " * 8):
    """A class decorator: the ``{parameters}`` place of the class's docstring filled with
    the table (``describe``), so that the docstring lists the parameters the node
    declares from it (nothing to fill under ``python -OO``)."""

    def fill(cls):
        if cls.__doc__:
            cls.__doc__ = cls.__doc__.replace("{parameters}", describe(table, indent))
        return cls

    return fill
