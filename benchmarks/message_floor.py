"""The cell's messages with no work behind them: what rclpy costs the closed loop a step.

    python benchmarks/message_floor.py [--steps 2000] [--executor events] [--processes]
    python benchmarks/message_floor.py --read-cost

``--read-cost`` times what rclpy spends on each message a step sends: serializing it and
reading it back into Python objects (rclpy.serialization, the conversions a publish and
a take make), µs each, the simulator node's own filled messages.

Three stand-ins of the cell's nodes keep the real ones' topics, message types,
subscriptions and the synchronous closed loop's order, and do nothing else:

- the driver: when the nominal twist and the correction stamped with step k have come,
  publishes step k+1's messages with the simulator node's own StepMessages and
  StepPublishers (/clock, /april/ranges, /april/driver_state, and the standard topics
  while somebody subscribes to them: here nobody);
- the controller (use_sim_time, as in the cell): for each range sample, publishes a
  correction (zero) and a compliance status;
- the sensing server (use_sim_time): subscribed to the driver state and the compliance
  status; for each driver state, publishes the nominal twist (zero).

ms per step is the driver's steps over the wall time they took; the same in one process
(one executor) or, with ``--processes``, each stand-in its own process. Against the
closed loop's ms per step over ROS (benchmarks/closed_loop.py), it is the part no faster
simulation, law or sequencer can take away. Discovery on localhost, a ROS_DOMAIN_ID of its
own (APRIL_BENCH_DOMAIN, default 64, plus 40); the processes it starts it ends.
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from closed_loop import end_processes
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from april_cli import rosenv
from april_description import names
from april_description.cell import load_cell
from april_interfaces.msg import ComplianceStatus, DriverState, RangeSample
from april_ros import messages
from april_ros.run_node import EXECUTORS
from april_sim.range_model import Reading
from april_sim.sim_node import StepPublishers
from april_sim.simulation import StepResult
from april_sim.step_messages import StepMessages

DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "64")) + 40
SENSORS = tuple(load_cell().sensors)
PERIOD_NS = 10_000_000


class Gather:
    """The parts of each stamp as they come; ``add`` says when a stamp has them all."""

    def __init__(self, parts):
        self.parts, self.pending = frozenset(parts), {}

    def add(self, stamp: int, part: str) -> bool:
        have = self.pending.setdefault(stamp, set())
        have.add(part)
        if have >= self.parts:
            del self.pending[stamp]
            return True
        return False


def still_step() -> StepResult:
    """One step's content, the same every step but its stamp (the robot still, every beam
    at 5 cm): what the stand-ins publish, and none of it is read."""
    return StepResult(
        time=0.0, stamp=0, step=0, q=np.zeros(6), qdot=np.zeros(6),
        ranges={n: Reading(0.05, 1e-6, 1.0) for n in SENSORS}, tool_true=np.eye(4),
        tool_reported=np.eye(4), commanded=np.zeros(6), applied=np.zeros(6), state=0,
        detail="", condition=1.0, velocity_scale=1.0, opening=0.06)


def stamp_ns(header) -> int:
    return messages.nanoseconds(header.stamp)


class Driver(Node):
    """Publishes a step's messages (april_sim.step_messages.StepMessages and
    april_sim.sim_node.StepPublishers, as the simulator node does) once both twists of
    the last step have come."""

    def __init__(self, steps: int, **kwargs):
        super().__init__("april_floor_driver", **kwargs)
        self.steps, self.step, self.times = steps, 0, []
        self.publishers_ = StepPublishers(self, load_cell())
        self.pose = (np.zeros(3), np.array([0.0, 0, 0, 1]), np.zeros((6, 6)))
        self.result = still_step()
        self.gather = Gather(("nominal", "correction"))
        for topic, part in ((names.NOMINAL_TWIST, "nominal"),
                            (names.TWIST_CORRECTION, "correction")):
            self.create_subscription(TwistStamped, topic,
                                     lambda m, part=part: self._on_twist(m, part), 10)
        self.start = self.create_timer(0.2, self._publish)     # until the graph answers

    def _on_twist(self, msg, part: str) -> None:
        if stamp_ns(msg.header) == self.step * PERIOD_NS and \
                self.gather.add(self.step, part) and self.step < self.steps:
            self.start.cancel()
            self.step += 1
            self._publish()

    def _publish(self) -> None:
        self.times.append(time.perf_counter())
        stamp = messages.time_from_nanoseconds(self.step * PERIOD_NS)
        self.result.step = self.step
        self.publishers_.publish(stamp, self.result, self.pose, 0)


class Controller(Node):
    """A zero correction and a status for each range sample."""

    def __init__(self, **kwargs):
        super().__init__("april_floor_controller", parameter_overrides=[
            Parameter("use_sim_time", value=True)], **kwargs)
        self.correction_pub = self.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
        self.status_pub = self.create_publisher(ComplianceStatus, names.COMPLIANCE_STATUS, 10)
        self.create_subscription(RangeSample, names.RANGES, self._on_ranges, 10)

    def _on_ranges(self, msg) -> None:
        header = Header(frame_id=names.TOOL_FRAME, stamp=msg.header.stamp)
        self.correction_pub.publish(TwistStamped(header=header))
        self.status_pub.publish(ComplianceStatus(header=header, sensors=list(SENSORS)))


class Sensing(Node):
    """A zero nominal twist for each driver state."""

    def __init__(self, **kwargs):
        super().__init__("april_floor_sensing", parameter_overrides=[
            Parameter("use_sim_time", value=True)], **kwargs)
        self.nominal_pub = self.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
        self.create_subscription(DriverState, names.DRIVER_STATE, self._on_state, 10)
        self.create_subscription(ComplianceStatus, names.COMPLIANCE_STATUS,
                                 lambda m: None, 10)

    def _on_state(self, msg) -> None:
        self.nominal_pub.publish(TwistStamped(header=msg.header))


def _spin(context, executor: str, nodes, until) -> None:
    spinner = EXECUTORS[executor](context=context)
    for node in nodes:
        spinner.add_node(node)
    try:
        while not until():
            spinner.spin_once(timeout_sec=0.1)
    finally:
        spinner.shutdown()
        for node in nodes:
            node.destroy_node()


def ms_per_step(driver: Driver) -> float:
    """The driver's wall ms per step, from its first answered step to its last."""
    t = driver.times[-(driver.steps):]
    return 1e3 * (t[-1] - t[0]) / max(len(t) - 1, 1)


def one_process(steps: int, executor: str = "events", domain: int = DOMAIN) -> dict:
    """The three stand-ins on one executor: ms per step."""
    return _drive(steps, executor, domain, stand_ins=True)


def three_processes(steps: int, executor: str = "events", domain: int = DOMAIN) -> dict:
    """The controller and the sensing stand-ins as processes, the driver here."""
    env = dict(os.environ)
    rosenv.apply(env)
    env["ROS_DOMAIN_ID"] = str(domain)
    procs = [subprocess.Popen([sys.executable, __file__, "--node", role, "--executor",
                               executor], env=env) for role in ("controller", "sensing")]
    try:
        return _drive(steps, executor, domain, stand_ins=False)
    finally:
        end_processes(procs)


def _drive(steps: int, executor: str, domain: int, stand_ins: bool) -> dict:
    """The driver (with the other two stand-ins beside it if ``stand_ins``) until it has
    made ``steps`` steps, or a minute more than they should take."""
    rosenv.apply(os.environ)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        driver = Driver(steps, context=context)
        others = [Controller(context=context), Sensing(context=context)] if stand_ins else []
        deadline = time.monotonic() + 60.0 + steps * 0.05
        _spin(context, executor, [driver, *others],
              lambda: driver.step >= steps or time.monotonic() > deadline)
        return {"ms_per_step": ms_per_step(driver), "steps": driver.step,
                "ok": driver.step >= steps}
    finally:
        context.try_shutdown()


def _serve(role: str, executor: str) -> int:
    """One stand-in until SIGTERM (for ``three_processes``)."""
    import signal

    rosenv.apply(os.environ)
    asked = []
    signal.signal(signal.SIGTERM, lambda *_: asked.append(1))
    context = Context()
    rclpy.init(context=context)
    try:
        node = {"controller": Controller, "sensing": Sensing}[role](context=context)
        _spin(context, executor, [node], lambda: bool(asked))
    finally:
        context.try_shutdown()
    return 0


def read_costs(repeats: int = 5000) -> dict:
    """``message -> (serialize µs, deserialize µs, bytes)`` for a filled step's messages
    (StepMessages), and the nine the sensing server read before /april/driver_state."""
    from rclpy.serialization import deserialize_message, serialize_message

    out = StepMessages(load_cell())
    result = still_step()
    stamp = messages.time_from_nanoseconds(PERIOD_NS)
    pose = (np.zeros(3), np.array([0.0, 0, 0, 1]), np.eye(6) * 1e-6)
    out.fill_samples(stamp, result, pose)
    out.fill_joints(stamp, result)
    out.fill_pose(stamp)
    out.fill_status(stamp, result, 0)
    for name in SENSORS:
        out.fill_range(stamp, name, result)
    costs = {}
    for name, msg in (("RangeSample", out.range_sample), ("DriverState", out.state),
                      ("Range", out.ranges[SENSORS[0]]), ("JointState", out.joints),
                      ("PoseWithCovarianceStamped", out.pose), ("RobotStatus", out.status),
                      ("Clock", out.clock)):
        start = time.perf_counter()
        for _ in range(repeats):
            data = serialize_message(msg)
        written = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(repeats):
            deserialize_message(data, type(msg))
        read = time.perf_counter() - start
        costs[name] = (1e6 * written / repeats, 1e6 * read / repeats, len(data))
    nine = 6 * costs["Range"][1] + sum(costs[n][1] for n in (
        "JointState", "PoseWithCovarianceStamped", "RobotStatus"))
    costs["the nine (six Range, joints, pose, status), read"] = (float("nan"), nine, 0)
    return costs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--executor", choices=tuple(EXECUTORS), default="events")
    parser.add_argument("--processes", action="store_true",
                        help="the controller and the sensing stand-ins in processes")
    parser.add_argument("--read-cost", action="store_true",
                        help="µs to serialize and to read back each message of a step")
    parser.add_argument("--node", choices=("controller", "sensing"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.node:
        return _serve(args.node, args.executor)
    if args.read_cost:
        for name, (written, read, size) in read_costs().items():
            print(f"{name:48s} serialize {written:6.1f} us  read {read:6.1f} us  "
                  f"{size} bytes")
        return 0
    run = three_processes if args.processes else one_process
    r = run(args.steps, args.executor)
    print(f"{'three processes' if args.processes else 'one process'} {args.executor}: "
          f"{r['ms_per_step']:.3f} ms per step over {r['steps']} steps")
    return 0 if r["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
