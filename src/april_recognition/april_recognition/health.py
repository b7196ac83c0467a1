"""The recognition nodes' health, judged once a second (pure Python; published on
/diagnostics by april_recognition.recognize_server and recognition_node through
april_ros.diagnostics).

Levels of the Recognize server (docs/diagnostics.md):

- ERROR: the last recognition ended for a fault of the cell: a sensing goal that ended
  in a contact, with the driver or the controller silent, or for a failed sensor; the
  sensing server gone silent; the cell stopping because a node died.
- WARN: the last recognition ended without an answer (budget spent, nothing left to
  tell the hypotheses apart, no hypothesis, not located, contradicted, a timeout, a
  bad goal); a decision (the next feature, or a goal's end taken in) took longer than
  SLOW_DECISION of wall time.
- OK: otherwise, idle or recognizing.

Of the recognition node: WARN when a feature or a prior was refused since the last
report, OK otherwise.
"""

from april_description.health import ERROR, WARN, Status, judged

#: Wall seconds a decision may take before the server says it is slow (WARN): the robot
#: waits, still, while it is made.
SLOW_DECISION = 5.0


def recognize_health(*, running: str | None, objects, decision_seconds,
                     decisions: int, last_end: tuple | None, faulted: bool) -> Status:
    """The Recognize server's Status.

    Parameters
    ----------
    running : str or None
        The action of the goal running (``recognize``, ``recognize scene``), or None.
    objects : sequence of (str, int, str or None)
        The current (or last) recognition's objects: label, hypotheses left, and how it
        ended (None while it goes on).
    decision_seconds : sequence of float
        The wall time of each decision since the last report (s).
    decisions : int
        Decisions since the start.
    last_end : (bool, str) or None
        The last goal's end: recognized, and its message; None before the first.
    faulted : bool
        Whether the last goal ended for a fault of the cell.
    """
    findings = []
    if last_end is not None and running is None:
        recognized, message = last_end
        if faulted:
            findings.append((ERROR, f"the last recognition ended for a fault: {message}"))
        elif not recognized:
            findings.append((WARN, f"the last recognition ended without an answer: "
                                   f"{message}"))
    slowest = max(decision_seconds, default=0.0)
    if slowest > SLOW_DECISION:
        findings.append((WARN, f"a decision took {slowest:.1f} s (more than "
                               f"{SLOW_DECISION:g} s, the robot still)"))
    shown = ", ".join(f"{label}: {end if end is not None else f'{left} hypotheses left'}"
                      for label, left, end in objects) or "-"
    fine = "idle" if running is None else f"{running}: {len(objects)} objects"
    mean = sum(decision_seconds) / len(decision_seconds) if decision_seconds else 0.0
    return judged(findings, (
        ("goal", running or "none"), ("objects", shown),
        ("decisions (last report)", len(decision_seconds)),
        ("decision time, mean (s)", round(mean, 3)),
        ("decision time, max (s)", round(slowest, 3)), ("decisions", decisions),
        ("last goal", "-" if last_end is None else last_end[1])), fine=fine)


def recognition_node_health(*, features: int, hypotheses: int, best: str,
                            refused: int, refused_last: str) -> Status:
    """The recognition node's Status: ``features`` held, ``hypotheses`` left (``best``:
    the best, in words), ``refused`` features or priors since the last report (the last
    one's reason ``refused_last``)."""
    findings = []
    if refused:
        findings.append((WARN, f"{refused} inputs refused since the last report: "
                               f"{refused_last}"))
    return judged(findings, (("features", features), ("hypotheses", hypotheses),
                             ("best", best or "-"), ("refused (last report)", refused)),
                  fine=f"{features} features, {hypotheses} hypotheses")
