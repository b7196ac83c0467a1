"""The compliance controller's health, judged once a second (pure Python; published on
/diagnostics by april_control.controller_node through april_ros.diagnostics).

Levels (docs/diagnostics.md):

- ERROR: the law is enabled and no range sample came in the last report's time: the
  robot moves without its correction (the driver halts it once the corrections go
  stale).
- WARN: a sample was answered with a zero correction (a selected sensor read nothing
  with its stamp, read out of range, or the sample was stale); more than half of the
  samples' corrections were saturated (the law works at its limits).
- OK: otherwise, enabled or not.
"""

from april_control.compliance import OUTCOME_NAMES
from april_description.health import ERROR, WARN, Status, judged, rate

#: The share of a report's samples saturated above which the law is said to work at its
#: limits (WARN).
SATURATED_SHARE = 0.5


def controller_health(counts: dict, elapsed: float, *, enabled: bool, sensors,
                      samples: int, zeroed: int) -> Status:
    """The controller's Status.

    Parameters
    ----------
    counts : dict
        Samples since the last report, by outcome (april_control.compliance.
        OUTCOME_NAMES: ``active``, ``saturated``, ``invalid_reading``, ...).
    elapsed : float
        Wall seconds since the last report.
    enabled : bool
        Whether a compliance is in force.
    sensors : sequence of str
        The sensors it uses.
    samples, zeroed : int
        Samples answered since the start, and those answered with a zero correction.
    """
    n = {name: int(counts.get(name, 0)) for name in OUTCOME_NAMES}
    total = sum(n.values())
    findings = []
    if enabled and total == 0:
        findings.append((ERROR, f"enabled on {', '.join(sensors)}, but no range sample in "
                                f"the last {elapsed:.1f} s: no correction"))
    bad = {"invalid": n["invalid_reading"], "missing": n["missing_reading"],
           "stale": n["stale"]}
    if sum(bad.values()):
        parts = ", ".join(f"{v} {k}" for k, v in bad.items() if v)
        findings.append((WARN, f"{sum(bad.values())} of {total} samples answered with a "
                               f"zero correction ({parts})"))
    if total and n["saturated"] > SATURATED_SHARE * total:
        findings.append((WARN, f"the correction saturated in {n['saturated']} of {total} "
                               "samples"))
    fine = (f"enabled on {', '.join(sensors)}" if enabled
            else "disabled: zero corrections")
    return judged(findings, (
        ("enabled", enabled), ("sensors", ", ".join(sensors) or "-"),
        ("samples per second", round(rate(total, elapsed), 1)),
        ("saturated (last report)", n["saturated"]),
        ("invalid readings (last report)", n["invalid_reading"]),
        ("missing readings (last report)", n["missing_reading"]),
        ("stale samples (last report)", n["stale"]),
        ("samples", samples), ("zero corrections", zeroed)), fine=fine)
