"""The simulator's speed over ROS: the real-time factor, and one step's cost split.

    python benchmarks/sim_speed.py [--rate 100] [--mode lockstep|synchronous] [--steps 2000]

In one process on the EventsExecutor: the simulator node at ``rate`` Hz of control, in
``lockstep`` (a listener on each range topic, a nominal twist every fifth step) or in the
``synchronous`` closed loop (the compliance controller beside it, the frontal pair
configured over the default scene's table, a nominal twist stamped with each step's time
answering its ranges, as the sensing server does). Reported: the real-time factor over
``steps`` steps (simulated s per wall s, the node's start excluded) and one step's cost
split into the simulation (``CellSimulation.step``) and publishing its messages
(``_publish``), medians in µs, each timed around the call.
"""

import argparse
import os
import time

import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range

from april_cli import rosenv
from april_control import compliance as law
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_ros.run_node import EXECUTORS
from april_sim.sim_node import CellSimNode


def _timed(owner, name: str, into: list):
    """Wrap ``owner.name`` so that each call's wall time (s) is appended to ``into``."""
    function = getattr(owner, name)

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            into.append(time.perf_counter() - start)

    setattr(owner, name, timed)


def run(period: float, mode: str, steps: int, domain: int, executor: str = "events") -> dict:
    """``steps`` steps at ``period`` (s) in ``mode``; the real-time factor and the split."""
    rosenv.apply(os.environ)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    nodes = []
    spinner = EXECUTORS[executor](context=context)
    try:
        sim = CellSimNode(context=context, parameter_overrides=[
            Parameter("control_period", value=period), Parameter("time_mode", value=mode),
            Parameter("publish_ground_truth", value=False)])
        nodes.append(sim)
        peer = Node("bench_peer", context=context)
        nodes.append(peer)
        nominal = peer.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
        synchronous = mode == "synchronous"

        def answer(msg):
            if synchronous or sim.sim.step_count % 5 == 0:
                out = TwistStamped()
                out.header.frame_id = names.TOOL_FRAME
                if synchronous:
                    out.header.stamp = msg.header.stamp
                out.twist.angular.z = 0.01
                nominal.publish(out)

        for sensor in sim.cell.sensors:
            peer.create_subscription(Range, names.range_topic(sensor),
                                     answer if sensor == "rf" else (lambda _m: None), 10)
        if synchronous:
            controller = ComplianceControllerNode(context=context, parameter_overrides=[
                Parameter("use_sim_time", value=True)])
            controller.configure(law.make_config(
                True, ["rf", "lf"], law.frontal_gain(-5.0, -20.0).ravel(), [0.05, 0.05],
                controller.ranges))
            nodes.append(controller)
        for node in nodes:
            node.get_logger().set_level(rclpy.logging.LoggingSeverity.WARN)
            spinner.add_node(node)
        sim_times, publish_times = [], []
        _timed(sim.sim, "step", sim_times)
        _timed(sim, "_publish", publish_times)
        deadline = time.monotonic() + 30.0
        while sim.sim.step_count < 1 and time.monotonic() < deadline:
            spinner.spin_once(timeout_sec=0.05)
        first, start = sim.sim.step_count, time.perf_counter()
        while sim.sim.step_count < first + steps:
            spinner.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        made = sim.sim.step_count - first
        return {"steps": made, "wall_s": wall, "real_time_factor": made * period / wall,
                "ms_per_step": 1e3 * wall / made,
                "simulation_us": float(np.median(sim_times) * 1e6),
                "publishing_us": float(np.median(publish_times) * 1e6),
                "misses": sim.pacer.misses}
    finally:
        spinner.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        context.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=100.0, help="control rate, Hz")
    parser.add_argument("--mode", choices=("lockstep", "synchronous"), default="lockstep")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--executor", choices=tuple(EXECUTORS), default="events")
    args = parser.parse_args()
    r = run(1.0 / args.rate, args.mode, args.steps,
            int(os.environ.get("ROS_DOMAIN_ID", "0")), args.executor)
    print(f"{args.mode} at {args.rate:g} Hz ({args.executor}): real-time factor "
          f"{r['real_time_factor']:.2f}, {r['ms_per_step']:.3f} ms per step (simulation "
          f"{r['simulation_us']:.0f} µs, publishing {r['publishing_us']:.0f} µs, medians), "
          f"{r['misses']} sync timeouts, {r['steps']} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
