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
    while the tool's positions span ``NAN_SPAN`` (the diagonal of their bounding box, summed
    over the motions between gaps): a
    spot on an edge reads NaN within a few centimetres of the tool's motion at most, a
    failed sensor wherever the tool goes. The span, not the path: the compliance holding
    a spot on an edge can dither the tool back and forth for seconds, 10 cm of path
    within 2 cm. Measured on the simulator (any_object's placements): in 122
    recognitions (seeds 0 to 121) no stretch went over 29 mm of path, its longest (3.5
    s) 23 mm; in 60 judging the precision from the features alone (``precision_from``
    features, seeds 0 to 59), whose goals follow edges longer, the widest spanned 34 mm
    (over 0.8 s) and the longest (5.5 s) 19 mm over 10 cm of path. Both must be passed:
    the span keeps the margin (1.5 times the widest, 2.2 times the widest of those that
    lasted ``NAN_TIME``, 23 mm at most), the time a slow motion from judging early.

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
#: ... while the tool's positions span this far (m; the diagonal of their bounding box):
#: a failed sensor.
NAN_SPAN = 0.05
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
        self._same: dict = {}            # sensor -> (reading, variance, samples in a row)
        self._nan: dict = {}             # sensor -> [seconds, low, high, carried metres]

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
            self._last_time = None
            self._same, self._nan = {}, {}
        elif self._last_time is not None and time <= self._last_time:
            return next(iter(self.failed.values()), "")       # a sample seen already
        dt, gap = 0.0, self._last_time is not None and time - self._last_time > GAP
        if self._last_time is not None and not gap:
            dt = time - self._last_time
        self._last_time = time
        for name in sorted(ranges):
            if name not in self.failed:
                why = self._judge(name, ranges[name], dt, position, gap)
                if why:
                    self.failed[name] = why
        return next(iter(self.failed.values()), "")

    def _judge(self, name: str, reading, dt: float, position, gap: bool) -> str:
        value, variance = float(reading.range), float(reading.variance)
        if math.isnan(value):
            self._same.pop(name, None)
            stretch = self._nan.get(name)
            if stretch is None:
                stretch = self._nan[name] = [0.0, position.copy(), position.copy(), 0.0]
            elif gap:            # the motion over a gap not counted: a box of its own after
                stretch[3] += float(np.linalg.norm(stretch[2] - stretch[1]))
                stretch[1], stretch[2] = position.copy(), position.copy()
            stretch[0] += dt
            np.minimum(stretch[1], position, out=stretch[1])
            np.maximum(stretch[2], position, out=stretch[2])
            span = stretch[3] + float(np.linalg.norm(stretch[2] - stretch[1]))
            if stretch[0] >= NAN_TIME and span >= NAN_SPAN:
                return (f"{name} read NaN for {stretch[0]:.1f} s while the tool went over "
                        f"{100 * span:.0f} cm (a spot on an edge reads NaN within a few "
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
