"""The ``main`` of every APRIL node: init, spin until Ctrl-C or SIGTERM, clean up.

A node that cannot start for bad input (a file, a parameter) raises ValueError in its
constructor; the program then prints one line ``<program>: error: <why>`` and exits 1,
without a traceback.
"""

import argparse
import signal
import sys

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

EXECUTORS = {
    "single": SingleThreadedExecutor,
    "multi": MultiThreadedExecutor,
    "events": EventsExecutor,
}


#: The executor a node runs on unless ``--executor`` says otherwise: the EventsExecutor,
#: the one that costs a message least (docs/control.md, "Executors", has the figures). It
#: answers services and ends on SIGTERM (tests/test_control_node.py checks both on every
#: executor), but in this rclpy it does not answer async service callbacks
#: (docs/control.md, "Executors"), so every service callback of the project is synchronous.
DEFAULT_EXECUTOR = "events"

#: The longest a node waits in the executor before it sees a signal (s).
SIGNAL_POLL = 0.1


def destroy_nodes(nodes) -> None:
    """Destroy ``nodes`` (last first) with their action servers and clients:
    ``Node.destroy_node`` leaves those alive, and their DDS entities would go on answering
    in the domain (to a later cell, or test, in the same process). The nodes must no
    longer be spun: shut their executor down, or remove them from it, first."""
    for node in reversed(list(nodes)):
        for waitable in list(node.waitables):
            if hasattr(waitable, "destroy"):
                waitable.destroy()
        node.destroy_node()


def run(make_node, program: str, args=None, executor: str | None = None) -> int:
    """Run the node ``make_node()`` makes, on the executor named ``executor``.

    The command line takes ``--executor single|multi|events`` (default DEFAULT_EXECUTOR)
    besides its ROS arguments; an ``executor`` given here overrides it.

    Parameters
    ----------
    make_node : callable
        Makes the node (after rclpy.init).
    program : str
        The executable's name, for messages.
    args : list of str, optional
        Command line (ROS arguments included); ``sys.argv`` if omitted.
    executor : str, optional
        ``single``, ``multi`` or ``events`` (rclpy.experimental.EventsExecutor).

    Returns
    -------
    int
        The exit status: 0, or 1 when the node could not start.
    """
    argv = sys.argv if args is None else args
    if executor is None:
        executor = executor_option(program, argv)
    return run_nodes(lambda nodes: nodes.append(make_node()), program, argv, executor)


def executor_option(program: str, argv: list) -> str:
    """The ``--executor`` of a node's command line ``argv`` (its ROS arguments ignored);
    argparse exits with status 2 naming what is wrong for anything else."""
    parser = argparse.ArgumentParser(prog=program)
    parser.add_argument("--executor", choices=tuple(EXECUTORS), default=DEFAULT_EXECUTOR,
                        help="the rclpy executor (default: %(default)s)")
    return parser.parse_args(remove_ros_args(argv)[1:]).executor


def run_nodes(make_nodes, program: str, args=None, executor: str = DEFAULT_EXECUTOR) -> int:
    """Run several nodes in this process, on one executor.

    The same as ``run`` for several nodes: ``make_nodes(nodes)`` appends each node to the
    list ``nodes`` as it makes it (so that those made before one that cannot start are
    destroyed too). Until Ctrl-C or SIGTERM (exit 0); a node that cannot start for bad
    input, or a callback that raises ValueError, prints one line ``<program>: error:
    <why>`` and exits 1.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # Ctrl-C and SIGTERM only ask: the loop ends after the callback in progress. A handler
    # that raised would raise inside whatever runs, a message being taken in rclpy's C++
    # among them, and turn into a RuntimeError there.
    asked = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda _number, _frame: asked.append(_number))
    nodes = []
    try:
        make_nodes(nodes)
        spinner = EXECUTORS[executor]()
        for node in nodes:
            spinner.add_node(node)
        # Not spin(): its wait has no timeout, and a Python signal handler runs only when
        # the wait returns. A node whose timers run on a stopped /clock (use_sim_time, the
        # simulator gone) would never wake, and would ignore SIGTERM.
        while rclpy.ok() and not asked:
            spinner.spin_once(timeout_sec=SIGNAL_POLL)
    except ValueError as error:  # includes ConfigError: a bad file or parameter
        print(f"{program}: error: {error}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        destroy_nodes(nodes)
        rclpy.try_shutdown()
    return 0

