"""The simulator's settings and the simulator node's parameters, written once (pure Python).

``PARAMETERS`` is the table of the cell_sim node's parameters (default, range or choices
or constraints, meaning with its unit): april_sim.sim_node declares it and its docstring
lists it, docs/sim.md carries it, and ``SimConfig``, the settings of
april_sim.simulation.CellSimulation, takes its defaults from it. ``sim_config`` makes the
SimConfig of the node's parameter values and refuses what a range cannot say (six
positive joint limits, the hard stop past the slowing).
"""

import math
from dataclasses import dataclass

from april_description.parameters import Parameter

#: The cell_sim node's parameters, read-only (april_sim.sim_node).
PARAMETERS = {
    "cell_file": Parameter("", "Cell file (gripper, sensors, robot error); empty: "
                               "april_description's config/cell.yaml"),
    "models_file": Parameter("", "Object model library; empty: april_description's "
                                 "config/models.yaml"),
    "scene_file": Parameter("", "Scene file, or the name of one of april_sim's config/scenes "
                                "(default, plane_near, plane_far); empty: default"),
    "time_mode": Parameter("synchronous", "How the simulation is paced",
                           choices=("lockstep", "synchronous", "realtime")),
    "control_period": Parameter(0.01, "Control period, s", 1e-4, 0.1),
    "transport_delay_samples": Parameter(3, "Delay of the robot controller, control periods",
                                         0, 100),
    "lag_time_constant": Parameter(0.015, "First-order lag of the robot controller, s "
                                          "(0: none)", 0.0, 1.0),
    "command_timeout": Parameter(0.1, "A twist older than this counts as zero, s",
                                 1e-3, 10.0),
    "sync_timeout": Parameter(1.0, "synchronous mode: longest wall-clock wait for a step's "
                                   "correction, s", 1e-3, 60.0),
    "start_timeout": Parameter(5.0, "synchronous mode: longest wall-clock wait for a "
                                    "compliance controller before the first step, s",
                               0.0, 600.0),
    "real_time_factor": Parameter(1.0, "realtime mode: simulated seconds per wall second",
                                  0.01, 100.0),
    "max_joint_velocity": Parameter((1.0, 1.0, 1.0, 2.0, 2.0, 2.0),
                                    "Joint velocity limits, rad/s",
                                    constraints="6 values > 0"),
    "max_joint_acceleration": Parameter((5.0, 5.0, 5.0, 10.0, 10.0, 10.0),
                                        "Joint acceleration limits, rad/s^2",
                                        constraints="6 values > 0"),
    "damping": Parameter(0.02, "Damped least-squares lambda", 0.0, 1.0),
    "lower_singularity_threshold": Parameter(
        30.0, "Jacobian condition number where slowing down starts", 1.0, 1e6),
    "hard_stop_singularity_threshold": Parameter(
        60.0, "Jacobian condition number where motion towards it stops", 1.0, 1e6),
    "seed": Parameter(0, "Seed of every random draw (sensor noise, positioning error, vision: "
                         "a stream each)", 0, 2**31 - 1),
    "gui": Parameter(False, "Open pybullet's window (needs a display)"),
    "publish_ground_truth": Parameter(True, "Publish the true tool pose and objects "
                                            "(/april/ground_truth/*), for evaluation"),
}

#: The SimConfig field each of its parameters sets.
CONFIG_FIELDS = {
    "control_period": "period", "transport_delay_samples": "delay_samples",
    "lag_time_constant": "lag", "command_timeout": "command_timeout",
    "max_joint_velocity": "max_joint_velocity",
    "max_joint_acceleration": "max_joint_acceleration", "damping": "damping",
    "lower_singularity_threshold": "lower_singularity_threshold",
    "hard_stop_singularity_threshold": "hard_stop_singularity_threshold", "seed": "seed",
}


@dataclass
class SimConfig:
    """The simulator's settings that are not the cell's or the scene's (SI units); the
    defaults are the node's (PARAMETERS, by CONFIG_FIELDS).

    Attributes
    ----------
    period : float
        Control period (s).
    delay_samples : int
        Transport delay of the robot controller (control periods).
    lag : float
        Time constant of the controller's first-order lag (s).
    command_timeout : float
        A command older than this (s) counts as zero.
    max_joint_velocity, max_joint_acceleration : tuple of 6 float
        rad/s and rad/s^2 per joint.
    damping : float
        Damped least-squares lambda.
    lower_singularity_threshold, hard_stop_singularity_threshold : float
        Jacobian condition numbers where slowing starts and where motion stops.
    seed : int
        Seed of every random draw (sensor noise, positioning error, vision).
    """

    period: float = PARAMETERS["control_period"].default
    delay_samples: int = PARAMETERS["transport_delay_samples"].default
    lag: float = PARAMETERS["lag_time_constant"].default
    command_timeout: float = PARAMETERS["command_timeout"].default
    max_joint_velocity: tuple = PARAMETERS["max_joint_velocity"].default
    max_joint_acceleration: tuple = PARAMETERS["max_joint_acceleration"].default
    damping: float = PARAMETERS["damping"].default
    lower_singularity_threshold: float = PARAMETERS["lower_singularity_threshold"].default
    hard_stop_singularity_threshold: float = (
        PARAMETERS["hard_stop_singularity_threshold"].default)
    seed: int = PARAMETERS["seed"].default


def sim_config(values: dict) -> SimConfig:
    """The SimConfig of the node's parameter values (``{name: value}``, arrays as tuples,
    as april_ros.parameters.declare_table returns them), checked beyond their ranges.

    Raises
    ------
    ValueError
        ``parameter max_joint_velocity: expected 6 finite values > 0, got [...]`` (or
        max_joint_acceleration); ``hard_stop_singularity_threshold must exceed
        lower_singularity_threshold``.
    """
    for name in ("max_joint_velocity", "max_joint_acceleration"):
        limits = values[name]
        if len(limits) != 6 or not all(math.isfinite(v) and v > 0 for v in limits):
            raise ValueError(f"parameter {name}: expected 6 finite values > 0, got "
                             f"{list(limits)}")
    config = SimConfig(**{field: values[name] for name, field in CONFIG_FIELDS.items()})
    if config.hard_stop_singularity_threshold <= config.lower_singularity_threshold:
        raise ValueError("hard_stop_singularity_threshold must exceed "
                         "lower_singularity_threshold")
    return config
