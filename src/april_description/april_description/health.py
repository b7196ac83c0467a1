"""What a node says of its health once a second (pure Python): the levels, one status,
and the counts over the second it is judged on.

Every APRIL node publishes one diagnostic_msgs/DiagnosticStatus on /diagnostics each
second of wall time (april_ros.diagnostics). Its level, message and key-values are made
by a pure rule of the node's own package from what the node counted (``Tally``):
april_sim.health, april_control.health, april_sensing.health, april_recognition.health;
docs/diagnostics.md lists the rules. A status's message names the worst of what was
found, its key-values everything a person reads at a glance.
"""

from dataclasses import dataclass

#: The levels, diagnostic_msgs/DiagnosticStatus's values.
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


@dataclass(frozen=True)
class Status:
    """One node's health.

    Attributes
    ----------
    level : int
        OK, WARN, ERROR or STALE.
    message : str
        What set the level, in words (several findings of that level joined by "; ").
    values : tuple of (str, str)
        The key-values, in the order a person reads them.
    """

    level: int
    message: str
    values: tuple = ()

    def value(self, key: str) -> str:
        """The value of ``key``; KeyError if it has none."""
        for k, v in self.values:
            if k == key:
                return v
        raise KeyError(key)


def judged(findings, values, fine: str) -> Status:
    """The Status of ``findings`` (``(level, text)`` each, any order): the worst level
    found, its texts joined by "; "; ``fine`` as the message when nothing is above OK.
    ``values``: ``(key, value)`` pairs, each value made a str."""
    worst = max((level for level, _ in findings), default=OK)
    texts = [text for level, text in findings if level == worst and level > OK]
    return Status(worst, "; ".join(texts) if texts else fine,
                  tuple((str(k), _text(v)) for k, v in values))


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return str(value)


class Tally:
    """Counts of named events, in all and since the last report (``report``).

    >>> t = Tally(); t.add("late"); t.add("late", 2); t.report()["late"]
    3
    >>> t.report()["late"], t.total["late"]
    (0, 3)
    """

    def __init__(self, *names: str):
        self.total = dict.fromkeys(names, 0)
        self._reported = dict.fromkeys(names, 0)

    def add(self, name: str, count: int = 1) -> None:
        """Count ``count`` more ``name`` events."""
        self.total[name] = self.total.get(name, 0) + int(count)

    def set_total(self, name: str, total: int) -> None:
        """``name`` counted elsewhere: its total is now ``total``."""
        self.total[name] = int(total)

    def report(self) -> dict:
        """The counts since the last report (every name seen), and start anew."""
        out = {k: v - self._reported.get(k, 0) for k, v in self.total.items()}
        self._reported = dict(self.total)
        return out


def rate(count: int, elapsed: float) -> float:
    """Events per second over ``elapsed`` s (0 for no time)."""
    return count / elapsed if elapsed > 0.0 else 0.0
