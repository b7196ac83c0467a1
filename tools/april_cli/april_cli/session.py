"""A short-lived ROS session for one command: a context, a node, a bounded spinner."""

import signal
import sys
import threading
import time
from contextlib import contextmanager

import rclpy
from rclpy.signals import SignalHandlerOptions


class Spinner:
    """Spins one executor in short steps, so that Ctrl-C (a flag, not an exception thrown
    into rclpy at a random point) and time limits are seen between steps."""

    def __init__(self, executor):
        self.executor = executor
        self.interrupted = threading.Event()

    def until(self, done, timeout: float | None = None, stop_on_interrupt: bool = True):
        """Spin until ``done()``; returns False on timeout or (if asked) on Ctrl-C."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not done():
            if stop_on_interrupt and self.interrupted.is_set():
                return False
            if deadline is not None and time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True


@contextmanager
def session(node_name: str):
    """A context of its own and one node on a SingleThreadedExecutor; yields
    ``(node, spinner)``. Ctrl-C sets ``spinner.interrupted`` instead of raising inside
    rclpy; everything is shut down on leaving."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(node_name, context=context, start_parameter_services=False)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spin = Spinner(executor)
        previous = signal.signal(signal.SIGINT, lambda *_: spin.interrupted.set())
        try:
            yield node, spin
        finally:
            signal.signal(signal.SIGINT, previous)
    finally:
        context.try_shutdown()
        sys.stdout.flush()
