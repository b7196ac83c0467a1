"""A rosbag2 file (MCAP) of the messages a run kept, written with the ``rosbags`` package.

The messages are kept serialized (CDR) as they arrived, with their topic, type and receive
time; ``write_bag`` writes them in one go at the end, so a run is not slowed by the disk.
``ros2 bag info``/``play`` and Foxglove read the result; the project's own message types
are registered from april_interfaces' installed .msg files.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def typestore(packages=("april_interfaces",)):
    """ROS 2 Jazzy's message types and those of ``packages`` (their msg/*.msg)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for package in packages:
        folder = Path(get_package_share_directory(package)) / "msg"
        for file in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(file.read_text(), f"{package}/msg/{file.stem}"))
    store.register(types)
    return store


def write_bag(path, messages, store=None) -> dict:
    """Write ``messages``, ``(topic, type "pkg/msg/Name", receive time ns, CDR bytes)`` in
    time order, to a new rosbag2 folder ``path`` (MCAP storage). Returns the message count
    per topic."""
    store = store or typestore()
    counts: dict = {}
    with Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for topic, msgtype, stamp, data in sorted(messages, key=lambda m: m[2]):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], int(stamp), bytes(data))
            counts[topic] = counts.get(topic, 0) + 1
    return counts
