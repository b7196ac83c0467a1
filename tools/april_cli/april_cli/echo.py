"""``april echo TOPIC [TYPE]``: what ``ros2 topic echo`` does.

Without TYPE the type is learnt from the graph, waiting a bounded time for a publisher.
The subscription's reliability follows the publishers' (best effort if any is), so that
sensor-data topics are received too.
"""

import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from april_cli.errors import CliError
from april_cli.interfaces import get_interface, message_to_yaml


def _discover_type(node, executor, topic: str, wait: float) -> str:
    deadline = time.monotonic() + wait
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types:
            if len(types) > 1:
                raise CliError(f"topic '{topic}' has more than one type: {', '.join(types)}")
            return types[0]
        if time.monotonic() >= deadline:
            raise CliError(
                f"topic '{topic}' has no publisher after {wait:g} s; give its TYPE to wait"
            )
        executor.spin_once(timeout_sec=0.1)


def _qos_for(node, topic: str) -> QoSProfile:
    qos = QoSProfile(depth=10)
    infos = node.get_publishers_info_by_topic(topic)
    if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


def echo(topic: str, type_name: str | None, count: int, timeout: float, wait: float) -> int:
    """Print messages of ``topic`` as YAML, each followed by ``---``.

    Parameters
    ----------
    count : int
        Stop after this many messages (0: never).
    timeout : float
        Give up (exit status 1) when no message came for this long, s (0: never).
    wait : float
        How long to wait for a publisher when TYPE is not given, s.
    """
    if not topic.startswith("/"):
        topic = "/" + topic
    context = rclpy.Context()
    # Keep the context alive on Ctrl-C (it arrives as KeyboardInterrupt) to clean up.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("april_echo", context=context, start_parameter_services=False)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        if type_name is None:
            type_name = _discover_type(node, executor, topic, wait)
        msg_type = get_interface(type_name, "msg")
        received = []

        def on_message(msg):
            received.append(1)
            print(message_to_yaml(msg) + "---", flush=True)

        node.create_subscription(msg_type, topic, on_message, _qos_for(node, topic))
        last = time.monotonic()
        seen = 0
        try:
            while not count or len(received) < count:
                executor.spin_once(timeout_sec=0.1)
                if len(received) != seen:
                    seen, last = len(received), time.monotonic()
                elif timeout and time.monotonic() - last > timeout:
                    raise CliError(f"no message on '{topic}' for {timeout:g} s")
        except KeyboardInterrupt:
            pass  # Ctrl-C ends an echo, as with ros2 topic echo
        return 0
    finally:
        context.try_shutdown()
