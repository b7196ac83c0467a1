"""Node parameters as tables (april_description.parameters): each parameter checked when it
is written, listed for docstrings and docs, its choices checked."""

import pytest


def test_a_parameter_is_checked_when_it_is_written():
    """A default of a kind a ROS parameter cannot hold, a range with one end, a default
    out of its range or not among its choices: refused naming what is wrong."""
    from april_description.parameters import Parameter

    with pytest.raises(TypeError) as refused:
        Parameter([1.0], "a list")
    assert str(refused.value) == ("a parameter's default is one of bool, float, int, str, "
                                  "tuple, not list")
    with pytest.raises(ValueError, match="needs both ends"):
        Parameter(1.0, "half a range", low=0.0)
    with pytest.raises(ValueError, match=r"default 2.0 out of its range \[0.0, 1.0\]"):
        Parameter(2.0, "out", 0.0, 1.0)
    with pytest.raises(ValueError, match="default 'c' not among"):
        Parameter("c", "a choice", choices=("a", "b"))
    assert Parameter(0.0, "at the low end", 0.0, 1.0).default == 0.0      # both ends in
    assert Parameter(1.0, "at the high end", 0.0, 1.0).default == 1.0
    for value, kind in ((1.0, "double"), (1, "integer"), ("", "string"), (True, "bool"),
                        ((1.0, 2.0), "double[]")):
        assert Parameter(value, "x").kind == kind
    assert Parameter(0.5, "x", 0.0, 1.0).limits == "0 to 1"
    assert Parameter(3, "x", 0, 2**31 - 1).limits == "0 to 2147483647"
    assert Parameter("a", "x", choices=("a", "b")).limits == "one of a, b"
    assert Parameter((1.0,), "x", constraints="6 values > 0").limits == "6 values > 0"
    assert Parameter("", "x").limits == ""


def test_a_table_is_listed_for_docstrings_and_docs_and_its_choices_checked():
    """``describe`` gives a docstring's line per parameter, ``markdown`` a table row;
    ``documented`` fills a class's ``{parameters}``; ``check_choices`` refuses a string
    not among its parameter's choices, naming it."""
    from april_description.parameters import (
        Parameter,
        check_choices,
        defaults,
        describe,
        documented,
        markdown,
    )

    table = {"speed": Parameter(0.05, "Largest speed, m/s", 0.001, 0.25),
             "mode": Parameter("fast", "How", choices=("fast", "slow")),
             "limits": Parameter((1.0, 2.0), "Joint limits, rad", constraints="2 values"),
             "gui": Parameter(False, "A window")}
    assert defaults(table) == {"speed": 0.05, "mode": "fast", "limits": (1.0, 2.0),
                               "gui": False}
    assert describe(table, indent="  ").splitlines() == [
        "  speed (double, 0.001 to 0.25; default 0.05): Largest speed, m/s",
        '  mode (string, one of fast, slow; default "fast"): How',
        "  limits (double[], 2 values; default [1, 2]): Joint limits, rad",
        "  gui (bool; default false): A window"]
    rows = markdown(table).splitlines()
    assert rows[:2] == ["| parameter | default | range | what it is |", "|---|---|---|---|"]
    assert rows[2] == "| `speed` | 0.05 | 0.001 to 0.25 | Largest speed, m/s |"
    assert rows[5] == "| `gui` | false |  | A window |"
    check_choices(table, {"mode": "slow", "speed": 9.0})
    with pytest.raises(ValueError, match="parameter mode: 'medium' is not one of fast, slow"):
        check_choices(table, {"mode": "medium"})

    @documented(table, indent="  ")
    class Node:
        """A node.

        Parameters
    {parameters}
        """

    assert "\n  mode (string, one of fast, slow; default \"fast\"): How" in Node.__doc__
    assert "{parameters}" not in Node.__doc__
