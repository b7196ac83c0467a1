"""The driver's health, judged once a second (pure Python; published on /diagnostics by
april_sim.sim_node through april_ros.diagnostics).

Levels (docs/diagnostics.md):

- ERROR: the robot is stopped by a contact (latched until /april/sim/reset).
- WARN: the robot was stopped, in a step since the last report, for a singularity, a
  joint limit or a bad command; a step went on without its command (synchronous mode's
  sync_timeout: the loop it closes is late or gone); no step was made in the last
  report's time.
- OK: otherwise: it steps, and the robot moves or holds.
"""

from april_description import robot_states
from april_description.health import ERROR, WARN, Status, judged, rate


def driver_health(counts: dict, elapsed: float, *, time_mode: str, sim_time: float,
                  period: float, contacts: int, state: int, detail: str,
                  last_stop: str = "", waiting_for: str = "") -> Status:
    """The driver's Status.

    Parameters
    ----------
    counts : dict
        Since the last report (april_description.health.Tally): ``steps`` made,
        ``late``: steps that went on without their command after sync_timeout, and the
        steps in each robot state, by its name (april_description.robot_states.NAMES).
    elapsed : float
        Wall seconds since the last report.
    time_mode : str
        ``synchronous``, ``lockstep`` or ``realtime``.
    sim_time : float
        Simulated time (s).
    period : float
        The control period (s of simulated time).
    contacts : int
        Contacts since the start (each stops the robot).
    state : int
        The last step's robot state (april_description.robot_states).
    detail : str
        Its detail: why it stopped, or that the commands went stale and it halted.
    last_stop : str
        The detail of the last step the robot was stopped in ("" for none yet).
    waiting_for : str
        What the next step waits for, in words ("" for nothing).
    """
    steps, late = counts.get("steps", 0), counts.get("late", 0)
    state_name = robot_states.NAMES[state]
    stopped = {robot_states.NAMES[s]: counts.get(robot_states.NAMES[s], 0)
               for s in robot_states.STOPPED}
    findings = []
    if state == robot_states.CONTACT:
        findings.append((ERROR, f"stopped by a contact: {detail}"))
    if sum(stopped.values()):
        parts = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in stopped.items() if n)
        findings.append((WARN, f"the robot stopped in {sum(stopped.values())} steps "
                               f"({parts}): {last_stop}"))
    if late:
        findings.append((WARN, f"{late} steps went on without their command (late or "
                               "missing corrections or nominal twists)"))
    if steps == 0 and elapsed > 0.0:
        findings.append((WARN, f"no step in the last {elapsed:.1f} s"
                               + (f": waiting for {waiting_for}" if waiting_for else "")))
    steps_per_second = rate(steps, elapsed)
    return judged(findings, (
        ("time mode", time_mode), ("simulated time (s)", round(sim_time, 3)),
        ("steps per second", round(steps_per_second, 1)),
        ("real-time factor", round(steps_per_second * period, 2)),
        ("late commands (last report)", late),
        ("stopped steps (last report)", sum(stopped.values())), ("contacts", contacts),
        ("robot state", state_name), ("detail", detail or "-"),
        ("last stop", last_stop or "-")),
        fine=f"stepping, robot {state_name}" + (f" ({detail})" if detail else ""))
