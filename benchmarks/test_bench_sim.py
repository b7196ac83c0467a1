"""Cell simulator speed (pytest-benchmark; `make benchmark`, not part of `make test`).

- The real-time factor of lockstep with the six sensors at 100 Hz and at 1 kHz control: the
  node stepping and publishing every topic (clock, joints, six ranges, tool pose, status,
  ground truth, footprints) with a subscriber on each range topic, the robot moving under
  a nominal twist. Reported as ``real_time_factor`` in the benchmark's extra info and
  printed.
- The cost of one sensor update (the six beams traced and read) and of one bare
  simulation step, without ROS.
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
from april_description import names
from april_description.cell import load_cell
from april_description.models import load_models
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
    tool = simulation.tool_pose()
    benchmark(simulation.read_sensors, tool)


def test_one_simulation_step_without_ros(benchmark, simulation):
    def step():
        simulation.command("nominal", [0.0, 0.0, 0.002, 0.0, 0.0, 0.01])
        simulation.step()

    benchmark(step)


def _lockstep_run(period: float) -> float:
    """Wall seconds for SIM_SECONDS of lockstep at ``period``, everything published."""
    rosenv.apply(os.environ)
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    try:
        node = CellSimNode(context=context, parameter_overrides=[
            Parameter("control_period", value=period), Parameter("time_mode", value="lockstep")])
        listener = Node("listener", context=context)
        received = [0]

        def count(_msg):
            received[0] += 1

        for sensor in node.cell.sensors:
            listener.create_subscription(Range, names.range_topic(sensor), count, 10)
        commander = listener.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(listener)
        steps = round(SIM_SECONDS / period)
        start = time.perf_counter()
        while node.sim.step_count < steps:
            if node.sim.step_count % 5 == 0:
                msg = TwistStamped()
                msg.header.frame_id = names.TOOL_FRAME
                msg.twist.linear.z, msg.twist.angular.z = 0.002, 0.01
                commander.publish(msg)
            executor.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()
        assert received[0] > 0
        return wall
    finally:
        context.try_shutdown()


@pytest.mark.parametrize("rate", [100, 1000])
def test_lockstep_real_time_factor(benchmark, rate):
    walls = []
    benchmark.pedantic(lambda: walls.append(_lockstep_run(1.0 / rate)), rounds=3,
                       iterations=1)
    rtf = SIM_SECONDS / np.median(walls)   # the stepping loop only, not the node's start
    benchmark.extra_info["real_time_factor"] = round(float(rtf), 2)
    benchmark.extra_info["control_rate_hz"] = rate
    print(f"\nlockstep at {rate} Hz, six sensors: real-time factor {rtf:.2f} "
          f"(median of {len(walls)} runs of {SIM_SECONDS:g} s simulated)")

