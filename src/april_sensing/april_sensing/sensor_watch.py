"""A proximity sensor that has failed, told from its readings (pure Python).

Two faults the readings themselves show, which the motions would otherwise take for the
world:

Stuck
    A noisy sensor (a finite reading with a variance over zero) repeats its reading bit
    for bit for ``STUCK_SAMPLES`` samples in a row. Its noise is continuous, so a healthy
    one does not (not twice in a row in 122 recognitions of the simulator); a sensor that
    reports
    no noise (variance 0) is not judged. A sensor stuck at ``+inf`` or ``-inf`` reads as
    one that sees nothing or is too close, and cannot be told from one here.
NaN
    A sensor reads NaN (a spot half on an edge, REP 117) over ``NAN_TIME`` of samples
    while the tool travels ``NAN_TRAVEL``: a spot on an edge reads NaN for a few
    centimetres of the tool's motion at most (in 122 recognitions of the simulator, seeds
    0 to 121 of the study's any_object: 29 mm over 1.4 s, and 23 mm over 3.5 s, the
    longest), a failed sensor wherever the tool goes. Both must be passed: the travel
    keeps the margin (3.4 times), the time a slow motion from judging early.

The watch lives across sensing goals (the sensing server keeps one; the ROS-free loop one
per recognition), fed each goal's observations in order: time between two samples more
than ``GAP`` apart (the robot still between goals) is not counted, nor the tool's motion
over it; a stamp more than ``GAP`` before the last starts a new stream (the clock went
back: a simulator restarted). A sensor judged failed stays so (``failed``) until
``reset``.

Units: s, m; tool positions in the world (m).
"""

import math

import numpy as np

#: Samples in a row of one bit-identical noisy reading that make a sensor stuck.
STUCK_SAMPLES = 5
#: NaN for this long (s of samples) ...
NAN_TIME = 3.0
#: ... while the tool travels this far (m): a failed sensor.
NAN_TRAVEL = 0.10
#: Samples further apart than this (s) are not one stretch of motion.
GAP = 0.1


class SensorWatch:
    """Judges each sensor's readings, observation by observation.

    ``update(time, position, ranges)`` returns the first failure it finds (a sentence that
    names the sensor and what it read), or ``""``; ``failed`` maps each failed sensor to
    its sentence.
    """

    def __init__(self):
        self.failed: dict = {}
        self._last_time = None
        self._last_position = None
        self._same: dict = {}            # sensor -> (reading, variance, samples in a row)
        self._nan: dict = {}             # sensor -> [seconds, metres]

    def reset(self) -> None:
        """Forget every judgement (a sensor replaced, a new cell)."""
        self.__init__()

    def update(self, time: float, position, ranges: dict) -> str:
        """One observation.

        Parameters
        ----------
        time : float
            The sample's stamp (s).
        position : array_like, shape (3,)
            The tool's origin in the world (m).
        ranges : dict
            ``sensor name -> observations.Reading`` (m, REP 117; variance m^2).

        Returns
        -------
        str
            The first failure found (already-failed sensors first), or ``""``.
        """
        position = np.asarray(position, dtype=float)
        if self._last_time is not None and time < self._last_time - GAP:
            # The clock went back (a simulator restarted): a new stream of samples, the
            # sensors judged failed still so.
            self._last_time = self._last_position = None
            self._same, self._nan = {}, {}
        elif self._last_time is not None and time <= self._last_time:
            return next(iter(self.failed.values()), "")       # a sample seen already
        dt, moved = 0.0, 0.0
        if self._last_time is not None and 0.0 <= time - self._last_time <= GAP:
            dt = time - self._last_time
            moved = float(np.linalg.norm(position - self._last_position))
        self._last_time, self._last_position = time, position
        for name in sorted(ranges):
            if name not in self.failed:
                why = self._judge(name, ranges[name], dt, moved)
                if why:
                    self.failed[name] = why
        return next(iter(self.failed.values()), "")

    def _judge(self, name: str, reading, dt: float, moved: float) -> str:
        value, variance = float(reading.range), float(reading.variance)
        if math.isnan(value):
            self._same.pop(name, None)
            spent = self._nan.setdefault(name, [0.0, 0.0])
            spent[0] += dt
            spent[1] += moved
            if spent[0] >= NAN_TIME and spent[1] >= NAN_TRAVEL:
                return (f"{name} read NaN for {spent[0]:.1f} s while the tool travelled "
                        f"{100 * spent[1]:.0f} cm (a spot on an edge reads NaN over a few "
                        "centimetres at most): the sensor has failed")
            return ""
        self._nan.pop(name, None)
        if not (math.isfinite(value) and variance > 0.0):
            self._same.pop(name, None)
            return ""
        before = self._same.get(name)
        count = before[2] + 1 if before and before[:2] == (value, variance) else 1
        self._same[name] = (value, variance, count)
        if count >= STUCK_SAMPLES:
            return (f"{name} is stuck: it read {value:.4f} m, bit for bit, {count} samples "
                    f"in a row (its noise, std {1e3 * math.sqrt(variance):.1f} mm, never "
                    "repeats a reading)")
        return ""
