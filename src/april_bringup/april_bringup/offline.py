"""Sensing goals run against the simulated cell without ROS: the whole closed loop.

For tests, benchmarks and Monte-Carlo studies: ``run_goal`` closes the loop the node graph
closes (simulator, compliance controller, sensing goal runner) in one Python loop, the way
the simulator's synchronous mode does over ROS. It drives the same
``april_sensing.runner.GoalRunner`` the sensing server drives, with the driver's samples
made by the nodes' own code: each step's DriverState filled as the simulator node fills
it (april_sim.step_messages.StepMessages) and read as the sensing server reads it
(april_sensing.conversions.driver_sample), so that the same goal gives the same commands
both ways. Per step ``k``:

1. the controller computes the correction from step k's readings with the compliance in
   force (april_control.compliance, as the controller node does on the ranges);
2. the runner answers step k's sample; a SetCompliance request it makes (with a zero
   nominal twist for step k) is taken at once: the configuration acts from step k+1's
   readings, as the controller node's does; a SetGripper request is the simulator's
   ``set_gripper`` at once (the simulator node answers it between steps too);
3. the correction and the nominal twist go to the simulator, which steps to k+1.
"""

from dataclasses import dataclass

import numpy as np

from april_control import compliance as law
from april_ros.messages import time_from_nanoseconds
from april_sensing import conversions
from april_sensing.goals import Outcome
from april_sensing.observations import TIMEOUT, SensingError
from april_sensing.runner import SUCCEEDED, DriverSample, GoalRunner, Sequencer
from april_sim.step_messages import StepMessages

#: The correction limits of the compliance controller node's defaults
#: (april_control.compliance.PARAMETERS).
LIMITS = law.Limits()


def driver_sample(sim, step, out: StepMessages) -> DriverSample:
    """One simulator step as the sensing server sees it over ROS.

    Parameters
    ----------
    sim : april_sim.simulation.CellSimulation
    step : april_sim.simulation.StepResult
        What ``sim`` made last.
    out : april_sim.step_messages.StepMessages
        The messages the simulator node would publish for it, refilled here.

    Returns
    -------
    DriverSample
        ``out``'s DriverState read by april_sensing.conversions.driver_sample, the
        controller's status stamped with the step's time (it answered before this step).
    """
    out.fill_samples(time_from_nanoseconds(step.stamp), step, sim.reported_pose(step))
    return conversions.driver_sample(out.state, sim.cell.sensors, compliance_time=step.time)


@dataclass
class OfflineRun:
    """What ``run_goal`` saw: the outcome or the error, the steps, and contacts."""

    outcome: Outcome | None
    error: SensingError | None
    steps: int
    sim_time: float
    contacts: int


def run_goal(sim, sequencer: Sequencer, max_steps: int = 100_000, on_step=None) -> OfflineRun:
    """Run one goal on a CellSimulation until it ends.

    Parameters
    ----------
    sim : april_sim.simulation.CellSimulation
    sequencer : Sequencer
        Not started.
    max_steps : int
        A bound on the loop (the sequencer's own timeout normally ends it first).
    on_step : callable, optional
        ``on_step(step_result, sample, twist)`` after the runner answered each sample
        (``twist`` the nominal twist sent for it, None once the goal ended), for tests.
    """
    ranges = law.sensor_ranges(sim.cell)
    config = law.DISABLED_CONFIG
    runner = GoalRunner(sequencer)
    out = StepMessages(sim.cell)
    contacts0, start = sim.contact_count, sim.step_count
    step = sim.step()
    ending = None
    for _ in range(max_steps):
        sample = driver_sample(sim, step, out)
        readings = {n: r.range for n, r in sample.ranges.items()}
        correction = law.correction(config, readings, ranges, LIMITS).twist
        answer = runner.on_sample(sample)
        if answer.request is not None:      # the controller takes it before the next step
            wanted = answer.request.compliance
            config = law.DISABLED_CONFIG if wanted is None else law.make_config(
                True, wanted.sensors, wanted.gain.ravel(), wanted.setpoints, ranges)
            runner.compliance_answered(True)    # no sample waited: it releases none
        ending = answer.ending
        if answer.gripper is not None:
            problem = sim.set_gripper(answer.gripper)
            for released in runner.gripper_answered(not problem, problem):
                ending = released.ending or ending
        if on_step is not None:
            on_step(step, sample, answer.twist)
        if ending is not None:
            break
        sim.command("correction", correction)
        sim.command("nominal", answer.twist)
        step = sim.step()
    else:
        ending = runner.abort(TIMEOUT, f"no outcome in {max_steps} steps")
    sim.command("nominal", np.zeros(6))
    sim.command("correction", np.zeros(6))
    error = None if ending.status == SUCCEEDED else SensingError(ending.cause, ending.detail)
    return OfflineRun(ending.outcome, error, sim.step_count - start, sim.time,
                      sim.contact_count - contacts0)
