"""Interface types by name, and messages to and from plain YAML data.

What rosidl_runtime_py does for ros2cli (``get_interface``, ``set_message_fields``,
``message_to_ordereddict``), which is not to be had on these machines. Works on any
generated rosidl Python type through its ``SLOT_TYPES`` introspection.
"""

import array
import importlib

import numpy as np
import yaml
from rosidl_parser import definition

from april_cli.errors import CliError

#: The kinds of interface a type name may name (its middle part: ``pkg/msg/Name``).
INTERFACE_KINDS = ("msg", "srv", "action")


def get_interface(type_name: str, kind: str):
    """The class of an interface named ``pkg/kind/Name`` (or ``pkg/Name``).

    Parameters
    ----------
    type_name : str
        For example ``april_interfaces/action/SenseFeature``.
    kind : str
        What the caller needs: one of INTERFACE_KINDS.

    Raises
    ------
    CliError
        If the name is malformed, the package is unknown or has no such interface.
    ValueError
        If ``kind`` is not one of INTERFACE_KINDS.
    """
    if kind not in INTERFACE_KINDS:
        raise ValueError(f"kind {kind!r}: one of {', '.join(INTERFACE_KINDS)}")
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] != kind:
        raise CliError(
            f"'{type_name}' is not a {kind} type name; expected PACKAGE/{kind}/NAME"
        )
    package, _, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ModuleNotFoundError:
        raise CliError(
            f"unknown interface package '{package}' (is the workspace sourced?)"
        ) from None
    cls = getattr(module, name, None)
    if cls is None or not isinstance(cls, type):
        raise CliError(f"package '{package}' has no {kind} '{name}'")
    return cls


def _type_of(slot: definition.NamespacedType):
    module = importlib.import_module(".".join(slot.namespaces))
    return getattr(module, slot.name)


_INT_RANGES = {
    "octet": (0, 2**8 - 1), "uint8": (0, 2**8 - 1), "char": (0, 2**8 - 1),
    "int8": (-(2**7), 2**7 - 1), "uint16": (0, 2**16 - 1), "int16": (-(2**15), 2**15 - 1),
    "uint32": (0, 2**32 - 1), "int32": (-(2**31), 2**31 - 1),
    "uint64": (0, 2**64 - 1), "int64": (-(2**63), 2**63 - 1),
}
_FLOATS = ("float", "double", "long double")


def _basic(value, typename: str, where: str):
    """Check a YAML scalar against a rosidl basic type (the generated setters do not, unless
    ROS_PYTHON_CHECK_FIELDS is set, and the C conversion then aborts the process)."""
    wrong = CliError(f"field '{where}' is {typename} and cannot be {value!r}")
    if typename == "boolean":
        if not isinstance(value, bool):
            raise wrong
        return value
    if isinstance(value, bool):
        raise wrong
    if typename in _FLOATS:
        if not isinstance(value, (int, float)):
            raise wrong
        return float(value)
    if typename in _INT_RANGES:
        low, high = _INT_RANGES[typename]
        if not isinstance(value, int):
            raise wrong
        if not low <= value <= high:
            raise CliError(f"field '{where}' is {typename}: {value} is outside [{low}, {high}]")
        return value
    if not isinstance(value, str):
        raise wrong
    return value


def _convert(value, slot, where: str):
    """Turn YAML data into a value of the type ``slot`` describes, checking it."""
    if isinstance(slot, definition.NamespacedType):
        msg = _type_of(slot)()
        if value is None:
            return msg
        if not isinstance(value, dict):
            raise CliError(f"field '{where}' is a {slot.name} and needs a mapping, got {value!r}")
        set_message_fields(msg, value, where)
        return msg
    if isinstance(slot, definition.AbstractNestedType):
        if not isinstance(value, list):
            raise CliError(f"field '{where}' is a sequence and needs a list, got {value!r}")
        if isinstance(slot, definition.Array) and len(value) != slot.size:
            raise CliError(f"field '{where}' needs exactly {slot.size} values, got {len(value)}")
        if isinstance(slot, definition.BoundedSequence) and len(value) > slot.maximum_size:
            raise CliError(
                f"field '{where}' takes at most {slot.maximum_size} values, got {len(value)}")
        return [_convert(v, slot.value_type, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(slot, definition.BasicType):
        return _basic(value, slot.typename, where)
    return _basic(value, "string", where)


def set_message_fields(msg, values: dict, prefix: str = "") -> None:
    """Fill ``msg`` from a mapping of field names to YAML data, recursively.

    Raises
    ------
    CliError
        Naming the field for an unknown field or a value of the wrong type or range.
    """
    if not isinstance(values, dict):
        raise CliError(f"{type(msg).__name__} needs a mapping of fields, got {values!r}")
    fields = msg.get_fields_and_field_types()
    slots = dict(zip(fields, msg.SLOT_TYPES, strict=True))
    for name, value in values.items():
        where = f"{prefix}.{name}" if prefix else str(name)
        if name not in slots:
            raise CliError(
                f"{type(msg).__name__} has no field '{where}' (fields: {', '.join(fields)})"
            )
        setattr(msg, name, _convert(value, slots[name], where))


def message_to_data(msg):
    """A message as plain Python data (dicts, lists, numbers, strings), field order kept."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_to_data(getattr(msg, name))
                for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (np.ndarray, array.array)):  # fixed-size and unbounded numeric arrays
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [message_to_data(v) for v in msg]
    if isinstance(msg, np.generic):
        return msg.item()
    if isinstance(msg, bytes):
        return list(msg)
    return msg


def message_to_yaml(msg) -> str:
    """A message as YAML, as ``ros2 topic echo`` prints it."""
    return yaml.safe_dump(message_to_data(msg), sort_keys=False, default_flow_style=False)


def parse_yaml_mapping(text: str, what: str) -> dict:
    """Parse the YAML of a goal or request; empty text is an empty mapping.

    Raises
    ------
    CliError
        If the YAML is malformed or not a mapping.
    """
    try:
        data = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or "not valid YAML"
        raise CliError(f"malformed YAML for the {what}{where}: {problem}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise CliError(f"the {what} must be a YAML mapping of fields, got {data!r}")
    return data
