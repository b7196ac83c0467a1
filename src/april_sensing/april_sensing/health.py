"""The sensing server's health, judged once a second (pure Python; published on
/diagnostics by april_sensing.sensing_node through april_ros.diagnostics).

Levels (docs/diagnostics.md):

- ERROR: the last goal ended for a fault of the cell: a contact, a driver or a
  controller that went silent, a failed sensor (the robot stopped). It stays ERROR until
  a later goal ends otherwise. A sensor judged failed (april_sensing.sensor_watch) is
  ERROR for as long as the server runs: every goal ends at once naming it.
- WARN: the last goal ended with the robot stopped for its own safety (a singularity, a
  joint limit); no driver state for longer than driver_timeout (the driver is gone or
  stalled); a goal waits for the driver or the controller before it can start.
- OK: otherwise, idle or sensing. A feature not found, a goal out of reach or refused
  is an answer, not a fault: the last goal's end says it, at OK.
"""

from april_description.health import ERROR, WARN, Status, judged
from april_sensing import observations as ob

#: Causes of a goal's end that are faults of the cell (ERROR).
FAULTS = (ob.CONTACT, ob.DRIVER_SILENT, ob.CONTROLLER_SILENT, ob.SENSOR_FAULT)
#: Causes that stopped the robot for its own safety (WARN).
SAFETY_STOPS = (ob.ROBOT_STOPPED,)


def sensing_health(*, goal: str | None, phase: str, goals: int, succeeded: int,
                   last_cause: str | None, last_message: str, last_fault: str,
                   driver_quiet: float, driver_timeout: float,
                   failed_sensors: dict | None = None) -> Status:
    """The sensing server's Status.

    Parameters
    ----------
    goal : str or None
        The goal running, in words (``plane``, ``edge``), or None.
    phase : str
        Its phase (the motion, or what it waits for: ``waiting for ...``).
    goals, succeeded : int
        Goals ended since the start, and those that succeeded.
    last_cause : str or None
        The cause the last goal ended with ("" for a success; None: no goal yet).
    last_message : str
        Its result's message.
    last_fault : str
        The last goal that ended for a fault or a safety stop, in words ("" for none).
    driver_quiet : float
        Wall seconds since the last driver state.
    driver_timeout : float
        The server's driver_timeout (s).
    failed_sensors : dict, optional
        ``sensor name -> why it is judged failed`` (SensorWatch.failed).
    """
    failed = dict(failed_sensors or {})
    findings = [(ERROR, f"sensor {why}") for _name, why in sorted(failed.items())]
    if last_cause in FAULTS:
        findings.append((ERROR, f"the last goal ended for a fault: {last_message}"))
    elif last_cause in SAFETY_STOPS:
        findings.append((WARN, f"the last goal stopped the robot: {last_message}"))
    if driver_quiet > driver_timeout:
        findings.append((WARN, f"no driver state for {driver_quiet:.1f} s (driver_timeout "
                               f"{driver_timeout:g} s)"))
    if goal is not None and phase.startswith("waiting"):
        findings.append((WARN, f"the {goal} goal is {phase}"))
    fine = "idle" if goal is None else f"sensing a{'n' if goal[0] in 'aeiou' else ''} {goal}"
    if goal is not None and phase:
        fine += f" ({phase})"
    last = ("-" if last_cause is None else "succeeded" if not last_cause
            else last_message)
    return judged(findings, (
        ("goal", goal or "none"), ("phase", phase or "-"), ("goals ended", goals),
        ("succeeded", succeeded), ("last goal", last), ("last fault", last_fault or "-"),
        ("driver state age (s)", round(driver_quiet, 2)),
        ("failed sensors", ", ".join(sorted(failed)) or "none")), fine=fine)
