"""The damping law of non-contact compliance (pure numpy; no rclpy).

Sagüés & Montano, eq. 1 and Fig. 2: each sample,

    ``dXc' = C (d_s - d_c)``

over the sensors selected for the task: ``d_c`` the measured distances (m), ``d_s`` their
setpoints (m), ``C`` six rows (``vx vy vz wx wy wz`` of the tool frame, the compliance
frame R) by one column per selected sensor, in (m/s)/m and (rad/s)/m. The driver adds the
correction to the nominal velocity. The paper's frontal pair correcting the approach and
the rotation about x is ``frontal_gain(c1, c2)``; the internal pair centring the gripper
on an edge and the external pair are other configurations of the same law.

A sample is the set of readings with one stamp, one message of the driver's
(``SampleOrder``). A missing reading,
an invalid one (REP 117 ``+-inf``, NaN, or outside the sensor's range) or a sample older
than the allowed age gives a zero correction and says why, never a correction from old
data. Corrections are saturated: the linear and the angular parts are scaled down, each
keeping its direction, to the configured norms.

``PARAMETERS`` is the compliance controller node's parameter table (default, range,
meaning): ``Limits`` takes its defaults from it, april_control.controller_node declares
it, and docs/control.md lists it.
"""

from dataclasses import dataclass, field

import numpy as np

from april_description.parameters import Parameter

TWIST_COMPONENTS = ("vx", "vy", "vz", "wx", "wy", "wz")

# Outcomes of a sample (april_interfaces/msg/ComplianceStatus numbers them the same).
DISABLED, ACTIVE, SATURATED, INVALID_READING, MISSING_READING, STALE = range(6)
OUTCOME_NAMES = ("disabled", "active", "saturated", "invalid_reading", "missing_reading",
                 "stale")


@dataclass(frozen=True)
class SensorRange:
    """What a sensor can read (m): readings outside ``[min_range, max_range]`` are invalid."""

    min_range: float
    max_range: float


def sensor_ranges(cell) -> dict:
    """``name -> SensorRange`` of every sensor of an april_description Cell."""
    return {name: SensorRange(s.model.min_range, s.model.max_range)
            for name, s in cell.sensors.items()}


@dataclass(frozen=True)
class ComplianceConfig:
    """One configuration of the law.

    Attributes
    ----------
    sensors : tuple of str
        The selected sensors, the column order of ``gain``.
    gain : numpy.ndarray, shape (6, n)
        C: rows ``vx vy vz wx wy wz`` (tool frame), a column per sensor; (m/s)/m, (rad/s)/m.
    setpoints : numpy.ndarray, shape (n,)
        d_s (m).
    """

    sensors: tuple
    gain: np.ndarray = field(repr=False)
    setpoints: np.ndarray = field(repr=False)

    @property
    def enabled(self) -> bool:
        return bool(self.sensors)

    def describe(self) -> str:
        if not self.enabled:
            return "compliance disabled: zero corrections"
        rows = [f"{name} {np.round(self.gain[i], 6).tolist()}"
                for i, name in enumerate(TWIST_COMPONENTS) if np.any(self.gain[i])]
        setpoints = ", ".join(f"{s} {d:g} m" for s, d in zip(self.sensors, self.setpoints,
                                                              strict=True))
        return (f"compliance on {', '.join(self.sensors)}: setpoints {setpoints}; "
                f"C rows {'; '.join(rows) or 'all zero'}")


DISABLED_CONFIG = ComplianceConfig((), np.zeros((6, 0)), np.zeros(0))


def make_config(enable: bool, sensors, gain_matrix, setpoints, ranges: dict) -> ComplianceConfig:
    """Check a SetCompliance request and make the configuration it asks for.

    Parameters
    ----------
    enable : bool
        False: the disabled configuration, whatever the other fields say.
    sensors : sequence of str
        Selected sensors, each a key of ``ranges``, no repeats.
    gain_matrix : sequence of float
        C row-major, ``6 * len(sensors)`` values.
    setpoints : sequence of float
        One per sensor, within its range (m).
    ranges : dict
        ``name -> SensorRange`` of the sensors the cell has.

    Returns
    -------
    ComplianceConfig

    Raises
    ------
    ValueError
        Naming the field and what is wrong with it.
    """
    if not enable:
        return DISABLED_CONFIG
    sensors = tuple(sensors)
    if not sensors:
        raise ValueError("sensors: enabling needs at least one sensor")
    for name in sensors:
        if name not in ranges:
            raise ValueError(f"sensors: unknown sensor {name!r} (the cell has "
                             f"{', '.join(ranges)})")
    repeated = sorted({s for s in sensors if sensors.count(s) > 1})
    if repeated:
        raise ValueError(f"sensors: {', '.join(repeated)} given more than once")
    n = len(sensors)
    gain = np.asarray(gain_matrix, dtype=float).ravel()
    if gain.size != 6 * n:
        raise ValueError(f"gain_matrix: {gain.size} values; C is 6 rows (vx vy vz wx wy wz) "
                         f"by {n} sensor column(s) = {6 * n} values, row-major")
    bad = np.flatnonzero(~np.isfinite(gain))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"gain_matrix[{i}] (row {TWIST_COMPONENTS[i // n]}, column "
                         f"{sensors[i % n]}) is {gain[i]}: C must be finite")
    setpoints = np.asarray(setpoints, dtype=float).ravel()
    if setpoints.size != n:
        raise ValueError(f"setpoints: {setpoints.size} values for {n} sensor(s)")
    for name, d in zip(sensors, setpoints, strict=True):
        r = ranges[name]
        if not (np.isfinite(d) and r.min_range <= d <= r.max_range):
            raise ValueError(f"setpoints: {d} m for {name} is outside its range "
                             f"[{r.min_range:g}, {r.max_range:g}] m")
    return ComplianceConfig(sensors, gain.reshape(6, n), setpoints)


def frontal_gain(c1: float, c2: float, span: float | None = None,
                 design_span: float | None = None) -> np.ndarray:
    """The paper's C for the frontal pair (columns rf, lf): ``[[c1, c1], [-c2, c2]]`` on the
    rows ``vz`` and ``wx``; shape (6, 2), (m/s)/m and (rad/s)/m.

    The angular row acts on the difference of the two ranges, which a tilt ``theta`` about
    the tool x makes ``span * tan(theta)``: the loop's gain in angle is ``c2 * span``. With
    ``span`` and ``design_span`` (m: the pair's span now, and the one ``c2`` was chosen and
    its stability analysed for, april_control.stability), ``c2`` is scaled by
    ``design_span / span``, so that a pair whose fingers are nearer together turns the tool
    as fast for the same tilt, with the stability margin of the design. The linear row acts
    on the sum and is the same at any span.

    Signs follow the frames: in this cell the tool z points at the surface (a positive
    ``vz`` shortens both readings) and RF sits on the tool's -y side (a positive ``wx``
    lengthens RF's reading), so the stable gains are negative here; the paper's Table 1
    models are stable for positive ones. ``april_control.stability`` gives the stable
    interval, with its sign, for any model.
    """
    if (span is None) != (design_span is None):
        raise ValueError("frontal_gain: give both span and design_span, or neither")
    if span is not None:
        if not (np.isfinite(span) and np.isfinite(design_span) and span > 0
                and design_span > 0):
            raise ValueError(f"frontal_gain: span {span} and design_span {design_span} must "
                             "be finite and > 0 (m)")
        c2 = c2 * design_span / span
    gain = np.zeros((6, 2))
    gain[2] = [c1, c1]
    gain[3] = [-c2, c2]
    return gain


#: The compliance controller node's parameters, read-only (april_control.controller_node).
PARAMETERS = {
    "cell_file": Parameter("", "Cell file (sensor names and ranges); empty: "
                               "april_description's config/cell.yaml"),
    "max_linear_correction": Parameter(0.05, "Largest linear correction, m/s (norm)",
                                       1e-4, 1.0),
    "max_angular_correction": Parameter(0.5, "Largest angular correction, rad/s (norm)",
                                        1e-4, 10.0),
    "max_sample_age": Parameter(0.05, "A sample older than this gives a zero correction, s",
                                1e-3, 10.0),
}


@dataclass(frozen=True)
class Limits:
    """Saturation of corrections: largest linear (m/s) and angular (rad/s) norms; by
    default the node's (PARAMETERS ``max_linear_correction``, ``max_angular_correction``)."""

    max_linear: float = PARAMETERS["max_linear_correction"].default
    max_angular: float = PARAMETERS["max_angular_correction"].default


@dataclass
class Correction:
    """The result of one sample: the twist to publish (tool frame; m/s, rad/s) and why."""

    twist: np.ndarray
    outcome: int
    detail: str
    errors: np.ndarray


def _saturate(part: np.ndarray, limit: float) -> tuple:
    norm = float(np.linalg.norm(part))
    if norm > limit:
        return part * (limit / norm), True
    return part, False


def correction(config: ComplianceConfig, readings: dict, ranges: dict,
               limits: Limits) -> Correction:
    """The damping law for one complete sample.

    Parameters
    ----------
    config : ComplianceConfig
    readings : dict
        ``sensor -> distance`` (m, REP 117) for at least the selected sensors.
    ranges : dict
        ``sensor -> SensorRange``.
    limits : Limits

    Returns
    -------
    Correction
        Zero twist with ``INVALID_READING`` if a selected reading is not a distance within
        its sensor's range; else ``C (d_s - d_c)``, saturated (``SATURATED``) or not
        (``ACTIVE``).
    """
    if not config.enabled:
        return Correction(np.zeros(6), DISABLED, "", np.zeros(0))
    distances = np.array([readings[s] for s in config.sensors], dtype=float)
    errors = config.setpoints - distances
    for name, d in zip(config.sensors, distances, strict=True):
        r = ranges[name]
        if not (np.isfinite(d) and r.min_range <= d <= r.max_range):
            what = {np.inf: "+inf (no return)", -np.inf: "-inf (too close)"}.get(d, str(d))
            return Correction(np.zeros(6), INVALID_READING,
                              f"{name} read {what}: zero correction", errors)
    twist = config.gain @ errors
    linear, cut_linear = _saturate(twist[:3], limits.max_linear)
    angular, cut_angular = _saturate(twist[3:], limits.max_angular)
    if cut_linear or cut_angular:
        parts = [p for p, cut in (("linear", cut_linear), ("angular", cut_angular)) if cut]
        return Correction(np.concatenate([linear, angular]), SATURATED,
                          f"{' and '.join(parts)} correction saturated", errors)
    return Correction(twist, ACTIVE, "", errors)


@dataclass
class Sample:
    """The readings of one stamp (ns). ``missing`` lists selected sensors that never came."""

    stamp: int
    readings: dict
    missing: tuple = ()


class SampleOrder:
    """Makes samples of the driver's range arrays (one message a sample), in stamp order.

    A sample holds the readings of the selected sensors; those the message does not carry
    are ``missing``. A message stamped no later than the last sample handed out is late (a
    repeat, or older data) and gives no sample, so no correction ever comes from old data.
    """

    def __init__(self):
        self.last = None
        self.late = 0

    def take(self, stamp: int, readings: dict, sensors) -> Sample | None:
        """The sample of one message stamped ``stamp`` (ns) with ``readings`` (sensor name
        -> m) for the selected ``sensors``, or None if it is late."""
        if self.last is not None and stamp <= self.last:
            self.late += 1
            return None
        self.last = stamp
        return Sample(stamp, {s: readings[s] for s in sensors if s in readings},
                      tuple(s for s in sensors if s not in readings))
