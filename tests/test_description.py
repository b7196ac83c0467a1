"""april_description: PUMA 560 kinematics, the cell file, the model library, the URDF."""

import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest
from file_tools import edited_copy
from ros_harness import april_command

import april_spmodel as sp
from april_description import names, puma560
from april_description.cell import SENSOR_NAMES, load_cell
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models, triangulate_polygon
from april_description.urdf import build_urdf

CELL_FILE = share_file("april_description", puma560.__file__, "config", "cell.yaml")
MODELS_FILE = share_file("april_description", puma560.__file__, "config", "models.yaml")


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def random_joints(rng, fraction=0.9):
    """Joints drawn uniformly from the middle ``fraction`` of each joint's range (rad)."""
    middle = (puma560.JOINT_LOWER + puma560.JOINT_UPPER) / 2
    half = (puma560.JOINT_UPPER - puma560.JOINT_LOWER) / 2
    return middle + rng.uniform(-fraction, fraction, 6) * half


def test_the_joint_limits_are_the_puma_560s_published_ones():
    # Corke's Robotics Toolbox for Python, models.DH.Puma560 (Wang & Chen 1991), deg.
    published = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]
    np.testing.assert_array_equal(np.degrees(puma560.JOINT_LOWER).round(9),
                                  [low for low, _ in published])
    np.testing.assert_array_equal(np.degrees(puma560.JOINT_UPPER).round(9),
                                  [high for _, high in published])


def test_limit_checks_know_each_joints_lower_and_upper_limit():
    q = np.zeros(6)
    assert puma560.limit_margin(q) == pytest.approx(np.radians(45.0))   # joints 2 and 3
    q[1] = np.radians(220.0)                    # inside joint 2's 225, past a symmetric 45
    assert puma560.limit_margin(q) == pytest.approx(np.radians(5.0))
    assert puma560.within_limits(q).all()
    assert not puma560.within_limits(q, margin=np.radians(6.0))[1]
    q[1] = np.radians(-50.0)
    assert puma560.limit_margin(q) == pytest.approx(np.radians(-5.0))
    np.testing.assert_array_equal(puma560.within_limits(q), [1, 0, 1, 1, 1, 1])
    assert puma560.describe_limit(2) == "-225 to 45 deg"


# --- kinematics --------------------------------------------------------------------------------
def test_zero_configuration_matches_the_dh_table_by_hand():
    t = puma560.forward_kinematics(np.zeros(6))
    # Upper arm along x (a2 + a3), shoulder offset d3 to -y, forearm up (d1 + d4).
    np.testing.assert_allclose(t[:3, 3], [0.4318 + 0.0203, -0.15005, 0.67183 + 0.4318],
                               atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=1e-12)


def test_forward_kinematics_is_the_product_of_the_dh_matrices(rng):
    def dh(theta, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                         [0, sa, ca, d], [0, 0, 0, 1]])

    for _ in range(50):
        q = random_joints(rng)
        product = np.eye(4)
        for i in range(6):
            product = product @ dh(q[i], puma560.DH_D[i], puma560.DH_A[i],
                                   puma560.DH_ALPHA[i])
        np.testing.assert_allclose(puma560.forward_kinematics(q), product, atol=1e-12)


def test_jacobian_matches_numeric_derivatives_of_the_tool_pose(rng):
    tool = load_cell().gripper.tool_in_flange
    for _ in range(20):
        q = random_joints(rng)
        jac, t = puma560.jacobian(q, tool)
        h = 1e-7
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            plus = puma560.forward_kinematics(q + dq, tool)
            minus = puma560.forward_kinematics(q - dq, tool)
            np.testing.assert_allclose((plus[:3, 3] - minus[:3, 3]) / (2 * h), jac[:3, j],
                                       atol=1e-6)
            omega = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ t[:3, :3].T
            np.testing.assert_allclose([omega[2, 1], omega[0, 2], omega[1, 0]], jac[3:, j],
                                       atol=1e-6)


def test_joint_positions_of_the_wrong_shape_or_not_finite_are_refused():
    with pytest.raises(ValueError, match="shape"):
        puma560.forward_kinematics(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        puma560.forward_kinematics([0, 0, np.nan, 0, 0, 0])


# --- the cell: gripper and the six sensors -----------------------------------------------------
def test_the_cell_has_the_papers_six_sensors_where_fig_1_puts_them():
    cell = load_cell()
    assert tuple(cell.sensors) == SENSOR_NAMES
    beam = {n: s.mount[:3, 0] for n, s in cell.sensors.items()}
    where = {n: s.mount[:3, 3] for n, s in cell.sensors.items()}
    np.testing.assert_allclose(beam["rf"], [0, 0, 1])          # front: along the approach
    np.testing.assert_allclose(beam["lf"], [0, 0, 1])
    np.testing.assert_allclose(beam["rc"], -beam["lc"])       # internal: facing each other
    assert beam["rc"][1] > 0 > where["rc"][1]                 # right finger looks to +y
    assert beam["re"][1] < 0 and beam["le"][1] > 0            # external: facing out
    assert where["rf"][1] < 0 < where["lf"][1]                # right finger on -y
    for s in cell.sensors.values():
        r = s.mount[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    # Each lateral sensor sits on its finger's face.
    g = cell.gripper
    assert abs(where["rc"][1]) == pytest.approx(g.opening / 2)
    assert abs(where["re"][1]) == pytest.approx(g.opening / 2 + g.finger_thickness)


@pytest.mark.parametrize("opening", [0.0, 0.008, 0.03, 0.06, 0.08])
def test_the_sensors_move_with_the_fingers_symmetrically_about_the_tool_y_axis(opening):
    cell = load_cell()
    g = cell.gripper
    mounts = cell.mounts(opening)
    for name, sensor in cell.sensors.items():
        moved = mounts[name][:3, 3] - sensor.mount[:3, 3]
        # along y only, by the finger's half of the change, outwards for an opening wider
        np.testing.assert_allclose(moved, [0.0, g.side(sensor.finger) * (opening - g.opening)
                                           / 2, 0.0], atol=1e-15)
        np.testing.assert_array_equal(mounts[name][:3, :3], sensor.mount[:3, :3])
    span = np.linalg.norm(mounts["rf"][:3, 3] - mounts["lf"][:3, 3])
    assert span == pytest.approx(g.pair_span(opening)) == pytest.approx(
        opening + g.finger_thickness)
    assert g.opening_for_span(span) == pytest.approx(opening)
    assert mounts["lc"][1, 3] - mounts["rc"][1, 3] == pytest.approx(opening)  # inner faces
    assert mounts["le"][1, 3] - mounts["re"][1, 3] == pytest.approx(opening + 2 *
                                                                    g.finger_thickness)


def test_the_default_opening_and_its_travel_come_from_the_cell_file():
    g = load_cell().gripper
    assert (g.opening, g.travel, g.opening_speed) == (0.06, (0.0, 0.08), 0.05)
    assert g.pair_span() == pytest.approx(0.072)
    cell = load_cell()
    assert all(m is s.mount for m, s in zip(cell.mounts().values(), cell.sensors.values(),
                                            strict=True))
    assert g.check_opening(0.08) == 0.08 and g.check_opening(0) == 0.0
    for bad, words in ((0.081, r"opening 0.081 m is outside the gripper's travel \[0, 0.08\]"),
                       (-0.001, "outside the gripper's travel"),
                       (float("nan"), "opening is not finite")):
        with pytest.raises(ValueError, match=words):
            g.check_opening(bad)
    with pytest.raises(ValueError, match="^goal.opening is not finite"):
        g.check_opening(float("inf"), "goal.opening")


def test_a_plain_number_is_a_gripper_whose_fingers_do_not_move(tmp_path):
    path = edited_copy(CELL_FILE, tmp_path, "  opening:\n", "  opening: 0.05\n  was:\n")
    text = path.read_text()
    start = text.index("  was:\n")
    end = text.index("  finger_length")
    path.write_text(text[:start] + text[end:])
    g = load_cell(path).gripper
    assert (g.opening, g.travel) == (0.05, (0.05, 0.05))
    with pytest.raises(ValueError, match=r"travel \[0.05, 0.05\]"):
        g.check_opening(0.04)


def test_range_model_noise_grows_with_distance():
    model = load_cell().sensor("rf").model
    assert model.nominal_std(model.reference_distance) == pytest.approx(model.noise_std)
    assert model.nominal_std(0.2) > model.nominal_std(0.1) > model.nominal_std(0.05)


def test_unknown_sensor_name_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="unknown sensor 'xx'.*rf, lf, rc, lc, re, le"):
        load_cell().sensor("xx")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("  rf: {finger: right, face: front}\n", "", "sensors: missing sensor.*rf"),
    ("  le: {finger: left, face: external}", "  le: {finger: left, face: external}\n"
     "  xf: {finger: left, face: front}", "sensors.xf: unknown sensor"),
    ("max_range: 0.30", "max_rnage: 0.30", "sensors.defaults.max_rnage: unknown field"),
    ("    default: 0.06", "    default: wide", "gripper.opening.default: expected a number"),
    ("    max: 0.08", "    max: 0.05", "gripper.opening.default: must be <= 0.05"),
    ("    min: 0.0 ", "    min: -0.01 ", "gripper.opening.min: must be >= 0"),
    ("    speed: 0.05", "    speeed: 0.05", r"gripper.opening: unknown field\(s\): speeed"),
    ("  opening:\n", "  opening: wide\n  was_opening:\n",
     "gripper.opening: expected a number .*or a mapping of default, min, max"),
    ("min_range: 0.02", "min_range: 0.5", "max_range: must be > 0.5"),
    ("rc: {finger: right, face: internal}", "rc: {finger: right, face: front}",
     "two sensors share a finger and face"),
    ("  positioning_std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]",
     "  positioning_std: [0.001, 0.001]", "robot.positioning_std: expected a list of 6"),
    ("face: external}", "face: outside}", "unknown value 'outside'"),
])
def test_bad_cell_files_are_refused_naming_the_file_and_field(tmp_path, old, new, message):
    path = edited_copy(CELL_FILE, tmp_path, old, new)
    with pytest.raises(ConfigError, match=message) as error:
        load_cell(path)
    assert str(error.value).startswith(str(path))


def test_unreadable_and_malformed_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="missing.yaml: cannot read"):
        load_cell(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("gripper: [1, 2\n")
    with pytest.raises(ConfigError, match="bad.yaml: line .*not valid YAML"):
        load_cell(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: \(top level\): expected a mapping"):
        load_cell(bad)


# --- the model library ------------------------------------------------------------------------
def test_models_are_closed_solids_with_their_features():
    library = load_models()
    assert {"block", "wedge", "l_block"} <= set(library.names())
    block = library["block"]
    assert len(block.faces) == 6 and len(block.edges) == 12
    assert all(e.dihedral == pytest.approx(np.pi / 2) and e.convex for e in block.edges)
    assert block.height == pytest.approx(0.05)
    top = next(f for f in block.faces if f.normal[2] > 0.9)
    assert top.area == pytest.approx(0.10 * 0.06)
    np.testing.assert_allclose(top.frame[:3, 2], [0, 0, 1])   # SPmodel plane: z outward
    wedge = library["wedge"]
    slope = sorted(e.dihedral for e in wedge.edges)[0]
    assert slope == pytest.approx(np.arctan2(0.05, 0.10))
    concave = [e for e in library["l_block"].edges if not e.convex]
    assert len(concave) == 1 and concave[0].dihedral == pytest.approx(1.5 * np.pi)
    # Footprint centroid of the L: 2/3 of the area in a 10 x 4 bar, 1/3 in a 5 x 4 one.
    np.testing.assert_allclose(library["l_block"].footprint_origin, [0.25 / 6, 0.2 / 6])


#: The models' volumes by hand (m^3): prisms of their base over their height.
VOLUMES = {
    "block": 0.10 * 0.06 * 0.05,
    "box": 0.16 * 0.12 * 0.06,
    "wedge": 0.10 * 0.06 * 0.05 / 2,
    "l_block": (0.10 * 0.08 - 0.05 * 0.04) * 0.05,
}


@pytest.mark.parametrize("name", sorted(VOLUMES))
def test_the_mesh_of_each_model_is_its_closed_solid(name):
    model = load_models()[name]
    tri = model.vertices[model.triangles]
    # Divergence theorem: the outward triangles enclose the model's volume exactly...
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume == pytest.approx(VOLUMES[name], rel=1e-12)
    # ... cover its faces' area exactly ...
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                axis=1).sum()
    assert area == pytest.approx(sum(f.area for f in model.faces), rel=1e-12)
    # ... and close: every directed edge of a triangle runs the other way in another one.
    directed = [(a, b) for t in model.triangles.tolist()
                for a, b in zip(t, t[1:] + t[:1], strict=True)]
    assert len(set(directed)) == len(directed)
    assert {(b, a) for a, b in directed} == set(directed)


def test_ear_clipping_covers_a_non_convex_polygon():
    poly = np.array([[0, 0], [10, 0], [10, 4], [5, 4], [5, 8], [0, 8]], float)
    triangles = triangulate_polygon(poly)
    assert len(triangles) == 4
    def twice_area(a, b, c):
        (ux, uy), (vx, vy) = poly[b] - poly[a], poly[c] - poly[a]
        return ux * vy - uy * vx

    assert all(twice_area(*t) > 0 for t in triangles)  # counter-clockwise, none degenerate
    area = sum(0.5 * twice_area(*t) for t in triangles)
    assert area == pytest.approx(60.0)


@pytest.mark.parametrize(("old", "new", "message"), [
    ("      - [4, 5, 6, 7]   # top", "", "not shared by another face"),
    ("      - [4, 5, 6, 7]   # top", "      - [7, 6, 5, 4]", "runs the same way"),
    ("      - [ 0.05,  0.03, 0.05]   # 6", "      - [ 0.05,  0.03, 0.07]   # 6",
     "is not planar"),
    ("      - [0, 3, 2, 1]   # base", "      - [0, 3, 2, 9]", "vertex index 9 out of range"),
    ("    reflectance: 0.8\n", "    reflectance: 0.8\n    colour: red\n",
     r"models.block: unknown field\(s\): colour"),
    ("    reflectance: 0.8\n", "    reflectance: 1.5\n", "reflectance: must be <= 1.0"),
    ("      - [-0.05, -0.03, 0.00]   # 0", "      - [-0.05, -0.03]", r"vertices\[0\]: expected"),
])
def test_bad_model_files_are_refused_naming_the_file_model_and_problem(tmp_path, old, new,
                                                                      message):
    path = edited_copy(MODELS_FILE, tmp_path, old, new, count=1)
    with pytest.raises(ConfigError, match=message) as error:
        load_models(path)
    assert str(error.value).startswith(f"{path}: models.block")


def test_a_model_not_resting_on_z_zero_is_refused(tmp_path):
    text = MODELS_FILE.read_text()
    start = text.index("  block:")
    end = text.index("  wedge:")
    lifted = text[start:end].replace(", 0.00]", ", 0.01]")
    path = tmp_path / "models.yaml"
    path.write_text(text[:start] + lifted + text[end:])
    with pytest.raises(ConfigError, match="must rest on z = 0"):
        load_models(path)


def test_unknown_model_names_the_library():
    library = load_models()
    known = ", ".join(sorted(library.names()))
    with pytest.raises(ValueError, match=rf"unknown model 'cube' \(the library .* has {known}\)"):
        library["cube"]


# --- the URDF ---------------------------------------------------------------------------------
def test_urdf_has_the_chain_the_tool_and_a_frame_per_sensor():
    robot = ET.fromstring(build_urdf(load_cell()))
    links = {link.get("name") for link in robot.iter("link")}
    assert {names.BASE_FRAME, names.FLANGE_FRAME, names.TOOL_FRAME} <= links
    assert {names.sensor_frame(s) for s in SENSOR_NAMES} <= links
    revolute = [j for j in robot.iter("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == list(puma560.JOINT_NAMES)
    lower = [float(j.find("limit").get("lower")) for j in revolute]
    upper = [float(j.find("limit").get("upper")) for j in revolute]
    np.testing.assert_allclose(lower, puma560.JOINT_LOWER, rtol=1e-11, atol=0)  # 12 digits
    np.testing.assert_allclose(upper, puma560.JOINT_UPPER, rtol=1e-11, atol=0)
    masses = [float(link.find("inertial/mass").get("value")) for link in robot.iter("link")
              if link.get("name").startswith("puma_link_")]
    np.testing.assert_allclose(masses, puma560.LINK_MASSES)


def _origin(element) -> np.ndarray:
    """The transform of a URDF <origin> (xyz, rpy about fixed axes)."""
    xyz = [float(v) for v in element.find("origin").get("xyz").split()]
    roll, pitch, yaw = (float(v) for v in element.find("origin").get("rpy").split())
    t = np.eye(4)
    t[:3, :3] = sp.angles_to_rotation([roll, pitch, yaw])
    t[:3, 3] = xyz
    return t


@pytest.mark.parametrize("opening", [0.0, 0.02, 0.06, 0.08])
def test_the_fingers_are_prismatic_joints_carrying_their_sensors(opening):
    cell = load_cell()
    g = cell.gripper
    robot = ET.fromstring(build_urdf(cell))
    joints = {j.get("name"): j for j in robot.iter("joint")}
    prismatic = [n for n, j in joints.items() if j.get("type") == "prismatic"]
    assert prismatic == list(names.FINGER_JOINTS)
    where = {}
    for finger in names.FINGERS:
        joint = joints[names.finger_joint(finger)]
        assert joint.find("parent").get("link") == names.TOOL_FRAME
        assert joint.find("child").get("link") == names.finger_frame(finger)
        limit = joint.find("limit")
        assert (float(limit.get("lower")), float(limit.get("upper"))) == (0.0, 0.04)
        assert float(limit.get("velocity")) == pytest.approx(g.opening_speed / 2)
        axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
        np.testing.assert_array_equal(axis, [0.0, g.side(finger), 0.0])
        slide = np.eye(4)
        slide[:3, 3] = axis * opening / 2           # the joint at half the opening
        where[names.finger_frame(finger)] = _origin(joint) @ slide
    mounts = cell.mounts(opening)
    for name, sensor in cell.sensors.items():
        joint = joints[f"{names.sensor_frame(name)}_joint"]
        parent = joint.find("parent").get("link")
        assert parent == names.finger_frame(sensor.finger)
        np.testing.assert_allclose(where[parent] @ _origin(joint), mounts[name], atol=1e-9)


def test_puma560_urdf_prints_the_urdf_and_refuses_a_bad_cell(ros, tmp_path):
    out = ros.run([*april_command(), "run", "april_description", "puma560_urdf"])
    assert out.returncode == 0, out.stderr
    assert ET.fromstring(out.stdout).get("name") == "april_puma560"
    bad = tmp_path / "cell.yaml"
    bad.write_text("gripper: {}\n")
    out = ros.run([*april_command(), "run", "april_description", "puma560_urdf",
                   "--cell", str(bad)])
    assert out.returncode == 1
    assert f"{bad}: gripper.palm: missing" in out.stderr
    assert "Traceback" not in out.stderr



def test_no_pose_puts_the_tool_farther_from_the_shoulder_than_the_outer_reach():
    """puma560.outer_reach bounds the tool point's distance from SHOULDER over the joint
    space (5,000 random joints within the limits), loose by at most the shoulder's
    offset (0.15 m), which lies across the arm rather than along it."""
    from april_description import puma560 as p5

    rng = np.random.default_rng(5)
    tool = np.eye(4)
    tool[2, 3] = 0.2
    lo, hi = p5.JOINT_LOWER, p5.JOINT_UPPER
    far = max(float(np.linalg.norm(p5.forward_kinematics(rng.uniform(lo, hi), tool)[:3, 3]
                                   - p5.SHOULDER)) for _ in range(5000))
    assert far <= p5.outer_reach(0.2)
    assert far > p5.outer_reach(0.2) - p5.DH_D[2]
