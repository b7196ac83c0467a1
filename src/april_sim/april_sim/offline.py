"""Sensing goals run against the simulated cell without ROS, and the scene's true features.

For tests, benchmarks and Monte-Carlo studies: ``run_goal`` closes the loop the node graph
closes (simulator, compliance controller, sensing sequencer) in one Python loop, the way
the simulator's synchronous mode does over ROS: the correction and the nominal twist
computed from step k's sample act from step k+1, and a compliance configuration takes
effect from the next sample, as a SetCompliance call would.

The true features come from the scene and the model library (world frame; m, rad), as
location vectors in the conventions of april_sensing.strategies' hypotheses.
"""

from dataclasses import dataclass

import numpy as np

from april_control import compliance as law
from april_sensing import spmodel as sp
from april_sensing.motions import Observation, Reading, SensingError, same_compliance
from april_sensing.strategies import Outcome, Sequencer
from april_sim import simulation as states

#: Robot states that stop a sensing goal (the others are IDLE, MOVING, SLOWED).
STOPPED_STATES = (states.SINGULARITY, states.JOINT_LIMIT, states.BAD_COMMAND)
LIMITS = law.Limits(0.05, 0.5)


def observation(sim, step, compliance_time) -> Observation:
    """The sequencer's view of one simulator step (the reported pose, the readings)."""
    ranges = {name: Reading(float(r.range), float(r.variance))
              for name, r in step.ranges.items()}
    return Observation(
        time=step.time, tool=sp.matrix_to_location(step.tool_reported),
        tool_cov=sim.cell.positioning_covariance, ranges=ranges,
        robot_fault=step.detail if step.state in STOPPED_STATES + (states.CONTACT,) else "",
        contact=step.state == states.CONTACT, compliance_time=compliance_time,
        joints=step.q.copy())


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
        ``on_step(step_result, command)`` after each step, for tests.
    """
    ranges = law.sensor_ranges(sim.cell)
    config, applied = law.DISABLED_CONFIG, None
    contacts0, start = sim.contact_count, sim.step_count
    step = sim.step()
    obs = observation(sim, step, None)
    try:
        command = sequencer.start(obs)
        for _ in range(max_steps):
            wanted = command.compliance
            pending = not same_compliance(wanted, applied)
            if pending:
                applied = wanted
                config = law.DISABLED_CONFIG if wanted is None else law.make_config(
                    True, wanted.sensors, wanted.gain.ravel(), wanted.setpoints, ranges)
            readings = {n: r.range for n, r in obs.ranges.items()}
            sim.command("correction", law.correction(config, readings, ranges, LIMITS).twist)
            sim.command("nominal", command.twist)
            step = sim.step()
            obs = observation(sim, step, step.time)
            if pending:
                sequencer.compliance_applied(obs)
            result = sequencer.step(obs)
            if on_step is not None:
                on_step(step, result)
            if isinstance(result, Outcome):
                _stop(sim)
                return OfflineRun(result, None, sim.step_count - start, sim.time,
                                  sim.contact_count - contacts0)
            command = result
        raise SensingError("timeout", f"no outcome in {max_steps} steps")
    except SensingError as error:
        _stop(sim)
        return OfflineRun(getattr(error, "outcome", None), error, sim.step_count - start,
                          sim.time, sim.contact_count - contacts0)


def _stop(sim) -> None:
    sim.command("nominal", np.zeros(6))
    sim.command("correction", np.zeros(6))


# --------------------------------------------------------------------------------------------
# The scene's true features
# --------------------------------------------------------------------------------------------

def _object(scene, name: str):
    for obj in scene.objects:
        if obj.name == name:
            return obj
    known = ", ".join(o.name for o in scene.objects)
    raise ValueError(f"no object {name!r} in the scene (known: {known})")


def true_face(scene, library, object_name: str, face: str) -> np.ndarray:
    """A face of an object: origin at its centroid, z its outward normal (world)."""
    obj = _object(scene, object_name)
    return sp.matrix_to_location(obj.pose @ library[obj.model].face(face).frame)


def true_edge(scene, library, object_name: str, a: int, b: int, face: str) -> np.ndarray:
    """The edge from vertex ``a`` to ``b`` of an object, as an EDGE hypothesis frame:
    origin at ``a``, x towards ``b``, z the outward normal of ``face`` (which holds the
    edge), y into that face (world)."""
    obj = _object(scene, object_name)
    model = library[obj.model]
    va, vb = (obj.pose[:3, :3] @ model.vertices[i] + obj.pose[:3, 3] for i in (a, b))
    z = obj.pose[:3, :3] @ model.face(face).normal
    x = (vb - va) / np.linalg.norm(vb - va)
    return np.concatenate([va, sp.rotation_to_angles(np.column_stack([x, np.cross(z, x), z]))])


def true_vertex(scene, library, object_name: str, vertex: int, along_x: int, along_y: int,
                face: str) -> np.ndarray:
    """A vertex as a VERTEX hypothesis frame: origin at it, x towards ``along_x``, z the
    outward normal of ``face``, y = z cross x (towards ``along_y`` for a right angle)."""
    frame = true_edge(scene, library, object_name, vertex, along_x, face)
    obj = _object(scene, object_name)
    towards = obj.pose[:3, :3] @ (library[obj.model].vertices[along_y]
                                  - library[obj.model].vertices[vertex])
    if towards @ sp.angles_to_rotation(frame[3:])[:, 1] <= 0:
        raise ValueError(f"vertex {along_y} is not on the +y side of the edge "
                         f"{vertex}-{along_x} in {face}")
    return frame


def perturbed(x, position_error, angle_error, rng=None) -> np.ndarray:
    """A hypothesis off the truth: ``x (+) e`` with ``e`` of the given size (m, rad) in
    random directions (or along fixed ones without ``rng``: x, y, z and about x, y, z
    equally)."""
    if rng is None:
        d, w = np.ones(3) / np.sqrt(3), np.ones(3) / np.sqrt(3)
    else:
        d, w = rng.normal(size=3), rng.normal(size=3)
        d, w = d / np.linalg.norm(d), w / np.linalg.norm(w)
    return sp.oplus(x, np.concatenate([position_error * d, angle_error * w]))
