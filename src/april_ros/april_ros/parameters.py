"""Read-only ROS parameters with descriptors, declared the same way by every APRIL node.

Each helper makes a ``ParameterDescriptor`` that ``ros2 param describe`` explains (type,
description, range or constraints); ``declare`` declares a table of them and turns rclpy's
refusals (a wrong type, a value out of range) into ``ValueError("parameter <name>: ...")``,
which ``april_ros.run_node.run`` prints as one line.
"""

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterException

STRING = ParameterType.PARAMETER_STRING
BOOL = ParameterType.PARAMETER_BOOL
DOUBLE_ARRAY = ParameterType.PARAMETER_DOUBLE_ARRAY


def double(low: float, high: float, text: str) -> ParameterDescriptor:
    """A read-only double in ``[low, high]``."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=text, read_only=True,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)])


def integer(low: int, high: int, text: str) -> ParameterDescriptor:
    """A read-only integer in ``[low, high]``."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=text, read_only=True,
        integer_range=[IntegerRange(from_value=low, to_value=high, step=1)])


def plain(kind: int, text: str, constraints: str = "") -> ParameterDescriptor:
    """A read-only parameter of ``kind`` (STRING, BOOL, DOUBLE_ARRAY, ...)."""
    return ParameterDescriptor(type=kind, description=text, read_only=True,
                               additional_constraints=constraints)


def declare(node, specs: dict) -> dict:
    """Declare ``{name: (default, descriptor)}`` on ``node``; returns ``{name: value}``.

    Raises
    ------
    ValueError
        ``parameter <name>: <why>`` when a given value has the wrong type or is out of
        range.
    """
    values = {}
    for name, (default, descriptor) in specs.items():
        try:
            values[name] = node.declare_parameter(name, default, descriptor).value
        except ParameterException as error:  # wrong type, out of range
            reason = str(error).removesuffix(f": {name}")
            raise ValueError(f"parameter {name}: {reason}") from None
    return values
