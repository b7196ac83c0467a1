"""The cell file: the gripper, its six infrared proximity sensors and the robot's error.

``load_cell()`` reads ``config/cell.yaml`` of this package (or another file) into frozen
dataclasses. Sensor mounts follow from the gripper geometry and each sensor's finger and
face, so the layout of Fig. 1 of the paper is written once.

The opening (between the fingers' inner faces) is a state of the gripper, within the
travel the cell file gives (``gripper.opening: {default, min, max, speed}``): each finger
moves half of it along the tool's y axis, symmetrically about it, and carries its three
sensors. ``sensor_mount`` and ``Cell.mounts`` give the sensor frames at any opening
(``Sensor.mount`` is the default opening's), ``Gripper.pair_span`` the frontal pair's
span (opening plus a finger's thickness); the URDF's finger joints
(april_description.urdf) and the simulator's sensors use these, the sensing server
chooses a goal's opening with them.

Frames: ``flange`` is PUMA DH frame 6; ``tool`` is the compliance frame R, origin between
the finger tips, z along the approach, y along the opening from the right finger to the
left, x = y cross z. A sensor frame has x along its beam (sensor_msgs/Range). Units: m, rad.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from april_description.config_file import Section, load_yaml, share_file, value_kind

#: The sensors of the paper, in the order of its distance vector d = (RF, LF, RC, LC, RE, LE).
SENSOR_NAMES = ("rf", "lf", "rc", "lc", "re", "le")
FINGERS = ("right", "left")
FACES = ("front", "internal", "external")


@dataclass(frozen=True)
class RangeModel:
    """The range model of one infrared proximity sensor (see config/cell.yaml).

    Attributes are in m and rad; ``field_of_view`` is the full cone angle.
    """

    min_range: float
    max_range: float
    field_of_view: float
    ray_rings: int
    noise_std: float
    reference_distance: float
    noise_exponent: float
    detection_threshold: float
    intensity_bias: float
    partial_return: float

    def nominal_std(self, distance):
        """Noise standard deviation (m) at ``distance`` (m), normal incidence, reflectance 1.

        This is what a driver that knows only the reading can report as its variance.
        """
        return self.noise_std * (np.asarray(distance) / self.reference_distance) ** (
            self.noise_exponent
        )


@dataclass(frozen=True)
class Sensor:
    """One proximity sensor on the gripper.

    Attributes
    ----------
    name : str
        ``rf`` ... ``le``.
    finger, face : str
        Where it sits: ``right``/``left``; ``front``/``internal``/``external``.
    mount : numpy.ndarray, shape (4, 4)
        The sensor frame in the tool frame (m); its x axis is the beam.
    model : RangeModel
        How it measures.
    """

    name: str
    finger: str
    face: str
    mount: np.ndarray = field(repr=False)
    model: RangeModel


@dataclass(frozen=True)
class Gripper:
    """The parallel-jaw gripper (m, rad, m/s). ``palm`` is the (x, y, z) size of the palm
    block; ``mount_pitch`` turns the gripper on a bracket about the flange y axis (0:
    straight on the flange, as in the paper's Fig. 1).

    ``opening`` is the default opening, between the fingers' inner faces (where the
    gripper starts, and what the sensing server uses unless a face needs less);
    ``opening_min`` and ``opening_max`` its travel (equal for fingers that do not move);
    ``opening_speed`` how fast the opening changes (each finger moves at half of it).
    A method's ``opening`` left None is the default one.
    """

    mount_pitch: float
    flange_to_tool: float
    palm: tuple
    opening: float
    finger_length: float
    finger_thickness: float
    finger_width: float
    sensor_inset: float
    opening_min: float | None = None
    opening_max: float | None = None
    opening_speed: float = 0.05

    @property
    def travel(self) -> tuple:
        """``(min, max)`` of the opening (m)."""
        lo = self.opening if self.opening_min is None else self.opening_min
        hi = self.opening if self.opening_max is None else self.opening_max
        return lo, hi

    def check_opening(self, opening, name: str = "opening") -> float:
        """``opening`` (m) as a float if it is finite and within the travel; otherwise
        ValueError naming ``name``."""
        value = float(opening)
        lo, hi = self.travel
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite: {value}")
        if not lo - 1e-12 <= value <= hi + 1e-12:
            raise ValueError(f"{name} {value:g} m is outside the gripper's travel "
                             f"[{lo:g}, {hi:g}] m")
        return value

    def _opening(self, opening) -> float:
        return self.opening if opening is None else float(opening)

    @property
    def tool_in_flange(self) -> np.ndarray:
        """The tool frame in the flange frame, shape (4, 4): ``Ry(mount_pitch)`` then
        ``flange_to_tool`` along the new z."""
        c, s = np.cos(self.mount_pitch), np.sin(self.mount_pitch)
        t = np.eye(4)
        t[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
        t[:3, 3] = t[:3, 2] * self.flange_to_tool
        return t

    @staticmethod
    def side(finger: str) -> float:
        """-1 for the right finger (on the tool's -y side), +1 for the left."""
        return -1.0 if finger == "right" else 1.0

    def finger_offset(self, finger: str, opening=None) -> float:
        """The y (tool frame, m) of a finger's inner face: ``side * opening / 2``; the
        finger's frame (its URDF link) is the tool frame moved there."""
        return self.side(finger) * self._opening(opening) / 2.0

    def finger_centre_y(self, finger: str, opening=None) -> float:
        """The y (tool frame, m) of a finger's mid-plane: negative for the right finger."""
        return self.side(finger) * (self._opening(opening) + self.finger_thickness) / 2.0

    def pair_span(self, opening=None) -> float:
        """The frontal pair's span at an opening (m): between the front sensors, on the
        fingers' mid-planes, the opening plus a finger's thickness."""
        return self._opening(opening) + self.finger_thickness

    def opening_for_span(self, span: float) -> float:
        """The opening (m) at which the frontal pair spans ``span`` (not clipped to the
        travel)."""
        return float(span) - self.finger_thickness


@dataclass(frozen=True)
class Cell:
    """Everything the cell file says.

    Attributes
    ----------
    gripper : Gripper
    sensors : dict
        ``name -> Sensor`` in the order of SENSOR_NAMES.
    positioning_std : numpy.ndarray, shape (6,)
        Standard deviations of the reported tool pose's differential location (tool frame;
        m, m, m, rad, rad, rad).
    positioning_correlation_time : float
        Correlation time of that error (s).
    file : str
        Where it was read from.
    """

    gripper: Gripper
    sensors: dict
    positioning_std: np.ndarray = field(repr=False)
    positioning_correlation_time: float
    file: str

    @property
    def positioning_covariance(self) -> np.ndarray:
        """Covariance of the robot positioning error, shape (6, 6), tool frame."""
        return np.diag(self.positioning_std**2)

    def mounts(self, opening=None) -> dict:
        """``name -> (4, 4)`` sensor frame in the tool frame at ``opening`` (m; None: the
        default, the sensors' ``mount``), in the order of SENSOR_NAMES."""
        if opening is None:
            return {n: s.mount for n, s in self.sensors.items()}
        return {n: sensor_mount(self.gripper, s.finger, s.face, opening)
                for n, s in self.sensors.items()}

    def sensor(self, name: str) -> Sensor:
        """One sensor by name; an unknown name raises ValueError listing the known ones."""
        try:
            return self.sensors[name]
        except KeyError:
            raise ValueError(
                f"unknown sensor {name!r} (the cell has {', '.join(self.sensors)})"
            ) from None


def _beam_frame(beam: np.ndarray, position: np.ndarray) -> np.ndarray:
    """A sensor frame with x along ``beam``; z is tool z for lateral beams, -tool x for
    frontal ones (so that y stays along tool y)."""
    x = beam / np.linalg.norm(beam)
    z = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.5 else np.array([-x[2], 0.0, 0.0])
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, y, z])
    t[:3, 3] = position
    return t


def sensor_in_finger(gripper: Gripper, finger: str, face: str) -> np.ndarray:
    """The frame of a sensor on ``finger``'s ``face`` in that finger's frame (the tool
    frame moved along y to the finger's inner face, ``Gripper.finger_offset``), shape
    (4, 4): where the finger carries it, whatever the opening."""
    side = gripper.side(finger)
    if face == "front":
        position = [0.0, side * gripper.finger_thickness / 2.0, 0.0]
        beam = [0.0, 0.0, 1.0]
    elif face == "internal":
        position = [0.0, 0.0, -gripper.sensor_inset]
        beam = [0.0, -side, 0.0]
    else:
        position = [0.0, side * gripper.finger_thickness, -gripper.sensor_inset]
        beam = [0.0, side, 0.0]
    return _beam_frame(np.array(beam), np.array(position))


def sensor_mount(gripper: Gripper, finger: str, face: str, opening=None) -> np.ndarray:
    """The frame of a sensor on ``finger``'s ``face`` in the tool frame at ``opening`` (m;
    None: the default), shape (4, 4): its frame in the finger moved with the finger."""
    t = sensor_in_finger(gripper, finger, face)
    t[1, 3] += gripper.finger_offset(finger, opening)
    return t


def _opening(g: Section) -> dict:
    """The gripper's opening fields of ``gripper.opening``: a number (fingers that do not
    move: the travel is that one value) or a mapping of ``default``, ``min``, ``max`` (m)
    and ``speed`` (m/s, how fast the opening changes; 0.05 if not given), with
    ``min <= default <= max``."""
    value = g.raw("opening")
    if isinstance(value, dict):
        o = g.section("opening")
        lo = o.number("min", low=0.0)
        hi = o.number("max", low=lo)
        default = o.number("default", low=lo, high=hi)
        speed = o.number("speed", 0.05, low=0.0, low_open=True)
        o.finish()
        return {"opening": default, "opening_min": lo, "opening_max": hi,
                "opening_speed": speed}
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        g.fail("expected a number (fingers that do not move) or a mapping of default, min, "
               f"max and speed (m, m/s), got {value_kind(value)}", "opening")
    fixed = g.number("opening", low=0.0, low_open=True)
    return {"opening": fixed, "opening_min": fixed, "opening_max": fixed}


def _range_model(section: Section, defaults: dict) -> RangeModel:
    merged = Section({**defaults, **section.data}, section.file, section.path())
    # Fields of a sensor's own section (not the defaults) are checked where they are written.
    min_range = merged.number("min_range", low=0.0, low_open=True)
    max_range = merged.number("max_range", low=min_range, low_open=True)
    model = RangeModel(
        min_range=min_range,
        max_range=max_range,
        field_of_view=merged.number("field_of_view", low=0.0, high=np.pi / 2),
        ray_rings=merged.integer("ray_rings", low=0, high=10),
        noise_std=merged.number("noise_std", low=0.0),
        reference_distance=merged.number("reference_distance", low=0.0, low_open=True),
        noise_exponent=merged.number("noise_exponent", low=0.0, high=4.0),
        detection_threshold=merged.number("detection_threshold", low=0.0, low_open=True),
        intensity_bias=merged.number("intensity_bias", low=0.0, high=1.0),
        partial_return=merged.number("partial_return", low=0.0, high=1.0),
    )
    merged.finish()
    return model


_MODEL_FIELDS = tuple(RangeModel.__dataclass_fields__)


def load_cell(path=None) -> Cell:
    """Read a cell file.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The file; this package's ``config/cell.yaml`` if omitted.

    Returns
    -------
    Cell

    Raises
    ------
    april_description.config_file.ConfigError
        The file is unreadable, lacks a field, has an unknown one or a value out of range,
        names an unknown sensor or lacks one of the six.
    """
    if path is None:
        path = share_file("april_description", __file__, "config", "cell.yaml")
    path = Path(path)
    top = load_yaml(path)

    g = top.section("gripper")
    palm = tuple(g.vector("palm", 3, low=0.0))
    gripper = Gripper(
        mount_pitch=g.number("mount_pitch", 0.0, low=-np.pi / 2, high=np.pi / 2),
        flange_to_tool=g.number("flange_to_tool", low=0.0, low_open=True),
        palm=palm,
        finger_length=g.number("finger_length", low=0.0, low_open=True),
        finger_thickness=g.number("finger_thickness", low=0.0, low_open=True),
        finger_width=g.number("finger_width", low=0.0, low_open=True),
        sensor_inset=g.number("sensor_inset", low=0.0),
        **_opening(g),
    )
    if gripper.finger_length + palm[2] > gripper.flange_to_tool:
        g.fail("finger_length + palm[2] exceed flange_to_tool: the palm would be behind the "
               "wrist centre")
    if gripper.sensor_inset > gripper.finger_length:
        g.fail("sensor_inset is longer than the finger", "sensor_inset")
    g.finish()

    r = top.section("robot")
    positioning_std = np.array(r.vector("positioning_std", 6, low=0.0))
    correlation = r.number("positioning_correlation_time", low=0.0)
    r.finish()

    s = top.section("sensors")
    d = s.section("defaults", {})
    defaults = {}
    for key in d.keys():
        if key not in _MODEL_FIELDS:
            d.fail(f"unknown field (known: {', '.join(_MODEL_FIELDS)})", key)
        defaults[key] = d.raw(key)
    sensors = {}
    for name in s.keys():
        if name == "defaults":
            continue
        if name not in SENSOR_NAMES:
            s.fail(f"unknown sensor (the paper's are {', '.join(SENSOR_NAMES)})", name)
        one = s.section(name)
        finger = one.string("finger", choices=FINGERS)
        face = one.string("face", choices=FACES)
        own = {k: v for k, v in one.data.items() if k not in ("finger", "face")}
        model = _range_model(Section(own, one.file, one.path()), defaults)
        sensors[name] = Sensor(name, finger, face, sensor_mount(gripper, finger, face), model)
    missing = [n for n in SENSOR_NAMES if n not in sensors]
    if missing:
        s.fail(f"missing sensor(s): {', '.join(missing)}")
    places = {(x.finger, x.face) for x in sensors.values()}
    if len(places) != len(sensors):
        s.fail("two sensors share a finger and face")
    s.finish()
    top.finish()
    return Cell(
        gripper=gripper,
        sensors={n: sensors[n] for n in SENSOR_NAMES},
        positioning_std=positioning_std,
        positioning_correlation_time=correlation,
        file=str(path),
    )
