"""Cell simulator speed (pytest-benchmark; `make benchmark`, not part of `make test`).

- The real-time factor of lockstep with the six sensors at 100 Hz and at 1 kHz control: the
  node stepping and publishing every topic (clock, joints, six ranges, tool pose, status,
  ground truth, footprints) with a subscriber on each range topic, the robot moving under
  a nominal twist. Reported as ``real_time_factor`` in the benchmark's extra info and
  printed.
- The cost of one sensor update (the six beams traced and read) and of one bare
  simulation step, without ROS.

Each checks what it timed (the readings against the beams' axes, the step's motion, the
steps made and the ranges received), so that a broken simulator fails it rather than
being timed.
"""

import os
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range

from april_cli import rosenv
from april_description import names, robot_states
from april_description.cell import load_cell
from april_description.models import load_models
from april_ros import messages
from april_sim.scene import load_scene
from april_sim.settings import SimConfig
from april_sim.sim_node import CellSimNode
from april_sim.simulation import CellSimulation

SIM_SECONDS = 2.0


@pytest.fixture
def simulation():
    library = load_models()
    sim = CellSimulation(load_cell(), library, load_scene(library), SimConfig())
    yield sim
    sim.close()


def test_one_sensor_update_six_beams(benchmark, simulation):
    """At the start pose the frontal pair reads the box top below it, within 5 sigma (and
    the 1 mm a cone's mean adds) of the distance along its beam's axis; the other four
    see nothing within their range (+inf, REP 117)."""
    tool = simulation.tool_pose()
    readings = benchmark(simulation.read_sensors, tool)
    assert set(readings) == set(simulation.cell.sensors)
    for name, reading in readings.items():
        sensor = simulation.cell.sensors[name]
        beam = tool @ sensor.mount
        axis, *_ = simulation.world.cast(beam[None, :3, 3], beam[None, :3, 0],
                                         sensor.model.max_range)
        if name in ("rf", "lf"):
            assert np.isfinite(axis[0]), name
            assert abs(reading.range - axis[0]) < 5 * np.sqrt(reading.variance) + 1e-3, name
        else:
            assert axis[0] == np.inf and reading.range == np.inf, name


def test_one_simulation_step_without_ros(benchmark, simulation):
    """Each step under a nominal twist along the tool z (its delay line filled first)
    moves the robot: every step made, the last MOVING with the twist commanded and
    applied along z, the tool gone down its own z from where it was, no contact."""
    nominal = np.array([0.0, 0.0, 0.002, 0.0, 0.0, 0.01])
    for _ in range(simulation.config.delay_samples + 2):
        simulation.command("nominal", nominal)
        simulation.step()
    before, made = simulation.tool_pose(), simulation.step_count

    def step():
        simulation.command("nominal", nominal)
        return simulation.step()

    result = benchmark(step)
    assert result.step == simulation.step_count > made
    assert result.state == robot_states.MOVING and simulation.contact_count == 0
    np.testing.assert_array_equal(result.commanded, nominal)
    assert result.applied[2] > 0 and result.applied[5] > 0
    moved = np.linalg.inv(before) @ result.tool_true              # in the tool frame before
    assert moved[2, 3] > 0 and np.linalg.norm(moved[:2, 3]) < moved[2, 3]


def _lockstep_run(period: float) -> dict:
    """SIM_SECONDS of lockstep at ``period``, everything published: the wall seconds of
    the stepping loop, the steps made, the stamps (ns) each range topic delivered, and
    how far the tool went along its own z (m)."""
    rosenv.apply(os.environ)
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    try:
        node = CellSimNode(context=context, parameter_overrides=[
            Parameter("control_period", value=period), Parameter("time_mode", value="lockstep")])
        listener = Node("listener", context=context)
        stamps = {sensor: [] for sensor in node.cell.sensors}
        for sensor in node.cell.sensors:
            listener.create_subscription(
                Range, names.range_topic(sensor),
                lambda msg, sensor=sensor: stamps[sensor].append(
                    messages.nanoseconds(msg.header.stamp)), 10)
        commander = listener.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(listener)
        steps = round(SIM_SECONDS / period)
        before = node.sim.tool_pose()
        start = time.perf_counter()
        while node.sim.step_count < steps:
            if node.sim.step_count % 5 == 0:
                msg = TwistStamped()
                msg.header.frame_id = names.TOOL_FRAME
                msg.twist.linear.z, msg.twist.angular.z = 0.002, 0.01
                commander.publish(msg)
            executor.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        moved = (np.linalg.inv(before) @ node.sim.tool_pose())[2, 3]
        made, period_ns = node.sim.step_count, node.sim.period_ns
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()
        return {"wall": wall, "steps": made, "stamps": stamps, "moved": moved,
                "period_ns": period_ns}
    finally:
        context.try_shutdown()


@pytest.mark.parametrize("rate", [100, 1000])
def test_lockstep_real_time_factor(benchmark, rate):
    """Each run makes its steps, every range topic delivers readings of those steps in
    order, and the tool goes down its z under the nominal twist."""
    runs = []
    benchmark.pedantic(lambda: runs.append(_lockstep_run(1.0 / rate)), rounds=3,
                       iterations=1)
    for run in runs:
        steps = round(SIM_SECONDS * rate)
        assert run["steps"] == steps and run["moved"] > 0
        for sensor, stamps in run["stamps"].items():
            assert stamps, f"no reading of {sensor}"
            assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), sensor
            assert all(s % run["period_ns"] == 0 and 0 < s <= steps * run["period_ns"]
                       for s in stamps), sensor
    walls = [run["wall"] for run in runs]
    rtf = SIM_SECONDS / np.median(walls)   # the stepping loop only, not the node's start
    benchmark.extra_info["real_time_factor"] = round(float(rtf), 2)
    benchmark.extra_info["control_rate_hz"] = rate
    print(f"\nlockstep at {rate} Hz, six sensors: real-time factor {rtf:.2f} "
          f"(median of {len(walls)} runs of {SIM_SECONDS:g} s simulated)")
