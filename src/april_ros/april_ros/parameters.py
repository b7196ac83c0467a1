"""Read-only ROS parameters with descriptors, declared the same way by every APRIL node.

A node's parameters are a table of april_description.parameters.Parameter (default,
range, description), kept beside the pure settings they configure; ``declare_table``
declares it with a ``ParameterDescriptor`` each (type, description, range or
constraints: what ``ros2 param describe`` shows) and turns rclpy's refusals (a wrong
type, a value out of range, a string not among its choices) into
``ValueError("parameter <name>: ...")``, which ``april_ros.run_node.run`` prints as one
line.
"""

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterException

from april_description.parameters import Parameter, check_choices

_TYPES = {"double": ParameterType.PARAMETER_DOUBLE, "integer": ParameterType.PARAMETER_INTEGER,
          "string": ParameterType.PARAMETER_STRING, "bool": ParameterType.PARAMETER_BOOL,
          "double[]": ParameterType.PARAMETER_DOUBLE_ARRAY}


def descriptor(p: Parameter) -> ParameterDescriptor:
    """The read-only descriptor of one parameter: its type, description and range (or
    choices and constraints, in words)."""
    d = ParameterDescriptor(type=_TYPES[p.kind], description=p.description, read_only=True)
    if p.low is not None and p.kind == "double":
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low),
                                                     to_value=float(p.high))]
    elif p.low is not None:
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    elif p.choices or p.constraints:
        d.additional_constraints = p.limits
    return d


def declare_table(node, table: dict) -> dict:
    """Declare ``{name: Parameter}`` on ``node``; returns ``{name: value}`` (an array as a
    tuple, as the table's defaults are).

    Raises
    ------
    ValueError
        ``parameter <name>: <why>`` when a given value has the wrong type, is out of
        range or is not among its choices.
    """
    values = {}
    for name, p in table.items():
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        try:
            value = node.declare_parameter(name, default, descriptor(p)).value
        except ParameterException as error:  # wrong type, out of range
            reason = str(error).removesuffix(f": {name}")
            raise ValueError(f"parameter {name}: {reason}") from None
        values[name] = tuple(value) if isinstance(p.default, tuple) else value
    check_choices(table, values)
    return values

