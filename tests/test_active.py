"""Active recognition without ROS: what can be sensed, what is safe to sense, what tells
the hypotheses apart, and one recognition run to the end against a sensing oracle; the
footprint's size as the fixed vision measures it."""

import zlib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import ndtr
from scipy.stats import chi2

import april_spmodel as sp
from april_description.cell import load_cell
from april_description.models import load_models
from april_recognition import active as ac
from april_recognition import choice as ch
from april_recognition import evidence as ev
from april_recognition import loop as lp
from april_recognition import models as rm
from april_recognition import predictions as pd
from april_recognition import probes as pr
from april_recognition import sensable as sn
from april_recognition import straddle as sd
from april_recognition import synthetic as syn
from april_recognition import wording
from april_recognition.files import load_query, query_text
from april_recognition.models import compile_library
from april_recognition.pruning import size_evidence
from april_recognition.recognizer import Hypothesis, Recognizer
from april_recognition.sensed import Footprint, InputError, SensedFeature, Support, footprint
from april_sensing import motions as mo
from april_sensing import observations as ob
from april_sensing import recovery as rc
from april_sensing.planning import Settings

LIBRARY = load_models()
MODELS = compile_library(LIBRARY)
RECOGNIZER = Recognizer(MODELS)
TABLE = Support(0.20)
#: The cell's sensing: the frontal pair 72 mm apart at the default opening, 12 mm closed.
LIMITS = sn.SensingLimits.from_settings(Settings.from_cell(load_cell()))
SENSABLE = sn.Sensable(MODELS, LIMITS)
FOOTPRINT_COV = np.diag([0.005**2, 0.005**2, np.radians(2.0) ** 2])
SIZE_STD = 0.005


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def measured_footprint(model, pose, rng) -> Footprint:
    """The fixed vision's footprint of a model at ``pose``: centre, yaw modulo pi, size and
    area, each with its noise (as april_sim.vision draws them)."""
    return syn.measured_footprint(model, pose, rng, FOOTPRINT_COV, SIZE_STD)


def exact(name, pose) -> Hypothesis:
    """A hypothesis of model ``name`` at ``pose`` with a tiny covariance."""
    return Hypothesis(name, np.asarray(pose, float), np.eye(6) * 1e-10, (), 0.0)


POSE = np.array([0.62, -0.05, 0.20, 0.0, 0.0, 0.35])


# --- the footprint's size ------------------------------------------------------------------

def test_the_footprint_size_keeps_the_models_of_that_base_only(rng):
    """Box, tall box, ramp and chamfered box share one base (16 x 12 cm); the block, the
    Ls, the wedge and the T do not (other extents, or the T's smaller area)."""
    fp = measured_footprint(MODELS["box"], POSE, rng)
    result = RECOGNIZER.recognize([], fp, TABLE)
    assert {h.model for h in result.hypotheses} == {"box", "tall_box", "ramp",
                                                    "chamfered_box"}
    for name in ("t_block", "block", "l_block"):
        assert size_evidence(MODELS[name], fp) is None
    # Without a measured size, every model stays.
    plain = Footprint(fp.x, fp.y, fp.yaw, fp.cov)
    assert len({h.model for h in RECOGNIZER.recognize([], plain, TABLE).hypotheses}) == 9


def test_the_size_rules_out_only_past_its_far_quantile_and_weighs_as_evidence(rng):
    """Over draws of the vision's noise the true model's size (3 measurements, 3 dof) is
    never cut (at SIZE_QUANTILE, 3000 draws cut it with probability 0.003); a size just
    inside the quantile's distance weighs, just past it rules the model out; and between
    two models of the footprint's base and of one 1 cm longer, the size favours the
    first by the likelihood ratio of the length alone."""
    from april_recognition.pruning import SIZE_QUANTILE, chi2_gate
    model, samples = MODELS["box"], 3000
    fails = sum(size_evidence(model, measured_footprint(model, POSE, rng)) is None
                for _ in range(samples))
    assert fails == 0
    size, std = np.array(model.model.footprint_size), 0.005
    reach = np.sqrt(chi2_gate(SIZE_QUANTILE, 2)) * std        # along the length, 2 dof
    fp = measured_footprint(model, POSE, rng)
    for off, kept in ((0.99 * reach, True), (1.01 * reach, False)):
        sized = Footprint(fp.x, fp.y, fp.yaw, fp.cov, size + [off, 0.0], std)
        assert (size_evidence(model, sized) is not None) == kept
    exact = Footprint(fp.x, fp.y, fp.yaw, fp.cov, size, std)
    longer = Footprint(fp.x, fp.y, fp.yaw, fp.cov, size - [0.01, 0.0], std)
    assert size_evidence(model, exact) - size_evidence(model, longer) == pytest.approx(
        0.5 * (0.01 / std) ** 2, rel=1e-9)


def test_a_bad_size_is_refused_naming_it():
    with pytest.raises(InputError, match="prior: length and width must be positive"):
        footprint(0.6, 0.0, 0.1, FOOTPRINT_COV, size=[0.16, -0.1], size_std=0.005)
    with pytest.raises(InputError, match="prior: size_std is not finite: nan"):
        footprint(0.6, 0.0, 0.1, FOOTPRINT_COV, size=[0.16, 0.12], size_std=np.nan)
    with pytest.raises(InputError, match="prior: size_std must be >= 0 m"):
        footprint(0.6, 0.0, 0.1, FOOTPRINT_COV, size=[0.16, 0.12], size_std=-0.005)
    with pytest.raises(InputError, match="prior: area must be >= 0"):
        footprint(0.6, 0.0, 0.1, FOOTPRINT_COV, size=[0.16, 0.12], size_std=0.005,
                  area=-1.0)


def test_the_query_file_carries_the_size(tmp_path, rng):
    fp = measured_footprint(MODELS["ramp"], POSE, rng)
    path = tmp_path / "q.yaml"
    path.write_text(query_text([], fp))
    _, back = load_query(path)
    np.testing.assert_allclose(back.size, fp.size)
    assert back.size_std == fp.size_std and back.area == pytest.approx(fp.area)


# --- what can be sensed, and safely --------------------------------------------------------

def test_targets_need_room_for_the_frontal_pair_at_the_opening_they_are_sensed_with():
    """A plane's spot has the half span of the pair it is sensed with, and the margin, of
    face all round; its region holds that pair (the opening the sensing server chooses
    for it: as wide as the region allows, up to the default 72 mm). The block's top, 6
    cm wide, too narrow for 72 mm, is sensed with the fingers closer; no edge of a
    model's base is a target (its crossing would go down onto the table)."""
    box = sn.targets(MODELS["box"], LIMITS)
    planes = [t for t in box if t.kind == sp.PLANE]
    assert {t.feature for t in planes} >= {"face_1"}           # the top
    for t in planes:
        face = MODELS["box"].model.face(t.feature)
        assert face.room(t.frame[:3]) >= t.span / 2 + LIMITS.margin - 1e-9
        assert t.span + 2 * LIMITS.margin <= t.length + 1e-9 <= LIMITS.plane_region + 1e-9
        assert LIMITS.narrowest_span - 1e-9 <= t.span <= LIMITS.pair_span + 1e-9
        assert t.span == pytest.approx(LIMITS.plane_span(t.length))
    top = next(t for t in planes if t.label == "face_1")
    assert top.span == pytest.approx(0.072)                    # the box's top: wide open
    block_top = [t for t in sn.targets(MODELS["block"], LIMITS)
                 if t.kind == sp.PLANE and t.feature == "face_1"]
    assert block_top and max(t.span for t in block_top) < 0.06 - 2 * LIMITS.margin + 1e-9
    base = MODELS["box"].model.base_face.name
    edges = {e.name: e for e in MODELS["box"].model.edges}
    assert not [t for t in box if t.kind == sp.EDGE and base in edges[t.feature].faces]


def test_edge_targets_are_where_a_crossing_finds_them_with_their_face_on_the_y_side():
    """An edge goal's frame: origin at an end, x along the edge, z the upper face's normal,
    y into that face; a box's edges where the model has them, a chamfer's 135 deg edge a
    crossing offset (jump / tan 45 deg = the jump) out across it."""
    jump = 0.005
    model = rm.RecognitionModel(load_models()["chamfered_box"], crossing_jump=jump)
    m = model.model
    edges = {e.name: e for e in m.edges}
    offsets = {}
    for t in sn.targets(model, LIMITS):
        if t.kind != sp.EDGE:
            continue
        e = edges[t.feature]
        assert rm.findable(e)
        r = sp.angles_to_rotation(t.frame[3:])
        assert np.isclose(abs(r[:, 0] @ e.direction), 1.0)
        face = rm.upper_face(m, e)
        np.testing.assert_allclose(r[:, 2], face.normal, atol=1e-9)
        mid = t.frame[:3] + r[:, 0] * e.length / 2
        geometric = (m.vertices[e.a] + m.vertices[e.b]) / 2
        offsets[t.feature] = float((geometric - mid) @ r[:, 1])      # out across the edge
        assert face.contains(mid + 0.01 * r[:, 1]) and not face.contains(mid - 0.01 * r[:, 1])
    chamfer_top = next(e.name for e in m.edges if {e.a, e.b} == {6, 7})
    assert offsets.pop(chamfer_top) == pytest.approx(jump)
    assert offsets and all(abs(v) < 1e-12 for v in offsets.values())     # the square ones


def test_a_crossing_finds_a_square_edge_at_once_and_a_slope_further_out():
    """The crossing offset: 0 at 90 deg (and sharper), jump / tan(pi - angle) beyond; a
    convex edge flatter than FLATTEST and a concave one are not found."""
    def edge(angle):
        return SimpleNamespace(dihedral=angle, convex=angle < np.pi)
    assert rm.crossing_offset(edge(np.pi / 2), 0.005) == 0.0
    assert rm.crossing_offset(edge(np.radians(80)), 0.005) == 0.0
    assert rm.crossing_offset(edge(np.radians(135)), 0.005) == pytest.approx(0.005)
    assert rm.crossing_offset(edge(np.radians(120)), 0.004) == pytest.approx(
        0.004 / np.tan(np.radians(60)))
    assert rm.findable(edge(rm.FLATTEST)) and not rm.findable(edge(rm.FLATTEST + 1e-6))
    assert not rm.findable(edge(1.5 * np.pi))


WIDE = sn.Target("face_1", sp.PLANE, np.zeros(6), 0.1, span=0.072)   # the fingers open


def test_the_beams_come_down_at_a_planes_origin_and_an_edges_face_point():
    """A plane goal's pair comes down at its origin; an edge goal's half its length along
    the edge and its inset into the face (the goal's x and y), goals given in integers
    as in floats."""
    edge = sn.Target("edge_1", sp.EDGE, np.zeros(6), 0.1, width=0.04, span=0.02, inset=0.02)
    spots = sd.beam_spots([WIDE, edge], [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]])
    np.testing.assert_allclose(spots, [[1.0, 0.0, 0.0], [0.05, 1.02, 0.0]], atol=1e-15)
    turned = sd.beam_spots([edge], [[0.6, 0.0, 0.2, 0.0, 0.0, np.pi / 2]])
    np.testing.assert_allclose(turned, [[0.58, 0.05, 0.2]], atol=1e-12)


def test_the_opening_for_a_span_is_to_the_micrometre_within_the_travel():
    """The opening that puts the pair a span apart (the default 60 mm for 72 mm), rounded
    to the micrometre and clipped to the travel; without the settings, refused."""
    assert LIMITS.opening_for(0.072) == pytest.approx(0.06, abs=1e-12)
    assert LIMITS.opening_for(0.03 + 4e-7) == 0.018
    assert LIMITS.opening_for(0.2) == 0.08 and LIMITS.opening_for(0.005) == 0.0
    with pytest.raises(ValueError, match="the fingers cannot move without the sensing's "
                                         "settings"):
        sn.SensingLimits().opening_for(0.03)


def test_a_spot_over_a_narrower_top_straddles_its_boundary():
    """The box's top centre is safe over the box itself; over the block (6 cm wide, the
    pair 7.2 cm apart) the beams would come down partly on its top and partly past it;
    with the fingers closed to a pair 2 cm apart, they come down on the block's top."""
    goal = sp.oplus(POSE, [0.0, 0.0, 0.06, 0.0, 0.0, 0.0])
    assert not sd.straddles(MODELS["box"], exact("box", POSE), WIDE, goal, LIMITS)
    assert sd.straddles(MODELS["block"], exact("block", POSE), WIDE, goal, LIMITS)
    narrow = sn.Target("face_1", sp.PLANE, np.zeros(6), 0.04, span=0.02)
    assert not sd.straddles(MODELS["block"], exact("block", POSE), narrow, goal, LIMITS)
    # Far from the object, nothing under the beams: a clean miss, not a straddle.
    away = goal.copy()
    away[:2] += 0.4
    assert not sd.straddles(MODELS["block"], exact("block", POSE), WIDE, away, LIMITS)


def test_a_slope_is_not_a_step_but_beams_on_two_faces_are_a_straddle():
    """Over the ramp's sloping top the depth under the fingers changes smoothly: no step;
    but where the pair's beams reach past the chamfered box's top onto its chamfer
    (smoothly too) the plane sensed would be biased: a straddle. Closer in, none."""
    goal = sp.oplus(POSE, [0.0, 0.0, 0.06, 0.0, 0.0, 0.0])
    assert not sd.straddles(MODELS["ramp"], exact("ramp", POSE), WIDE, goal, LIMITS)
    chamfered = exact("chamfered_box", POSE)             # its top: y from -6 to 4 cm
    near_chamfer = sp.oplus(POSE, [0.0, 0.01, 0.06, 0.0, 0.0, 0.0])
    assert sd.straddles(MODELS["chamfered_box"], chamfered, WIDE, near_chamfer, LIMITS)
    inside = sp.oplus(POSE, [0.0, -0.01, 0.06, 0.0, 0.0, 0.0])       # 1 cm to spare
    assert not sd.straddles(MODELS["chamfered_box"], chamfered, WIDE, inside, LIMITS)


def test_a_goal_finds_the_face_of_another_hypothesis_within_reach():
    """The box's top goal, on a tall box (3 cm higher), finds the tall box's top; on the
    block's pose turned aside, nothing."""
    goal = sp.oplus(POSE, [0.0, 0.0, 0.06, 0.0, 0.0, 0.0])
    found = pd.found_by(MODELS["tall_box"], exact("tall_box", POSE), sp.PLANE, goal, 0.1,
                         LIMITS)
    assert found is not None
    assert found[0][2] == pytest.approx(0.29, abs=1e-9)
    assert pd.found_by(MODELS["box"], exact("box", POSE + [0.5, 0, 0, 0, 0, 0]), sp.PLANE,
                        goal, 0.1, LIMITS) is None


# --- what tells hypotheses apart -----------------------------------------------------------

def test_the_top_tells_the_box_from_the_tall_box_but_not_from_itself_turned():
    """The information the box's top carries: between the box and the tall box (tops 3
    cm apart, mm noise) all but what a miss of both hides, ``-ln(1/2 + miss/2)`` nats of
    the ln 2 there is; between the box and its half turn (the same top) none."""
    top = next(t for t in sn.targets(MODELS["box"], LIMITS) if t.feature == "face_1")
    cov = np.diag([0.005, 0.005, 0.001, 0.005, 0.005, 0.035]) ** 2
    box = Hypothesis("box", POSE, cov, (), 0.0)
    tall = Hypothesis("tall_box", POSE, cov, (), 0.0)
    turned = Hypothesis("box", sp.oplus(POSE, sp.HALF_TURN_Z), cov, (), 0.0)
    miss, p = 0.05, np.array([0.5, 0.5])

    def information(first, second):
        found = [(0, top)]
        (_, seen, chances), = ch.predictions(SENSABLE, (first, second), [0, 1], found)
        assert all(o is not None for o in seen)          # both predict a face there
        # The top's middle has room to spare: the beams land on it whatever 5 mm moves.
        assert chances == pytest.approx([1.0, 1.0], abs=1e-4)
        return ch.expected_information(sp.PLANE, seen, p, miss, chances)

    assert information(box, tall) == pytest.approx(-np.log(0.5 + 0.5 * miss), rel=1e-3)
    assert information(box, turned) == pytest.approx(0.0, abs=1e-3)
    assert ch.entropy(p) == pytest.approx(np.log(2.0), rel=1e-12)


def test_a_hypothesis_that_predicts_nothing_is_told_apart_unless_the_feature_is_missed():
    """Two equally likely hypotheses, one predicting a face where the other predicts
    nothing: the outcomes overlap by sqrt(miss), and the information is
    ``-ln(1/2 + sqrt(miss)/2)``; with no miss it is all ln 2; with three, the third
    predicting what the first does, the pair that predicts alike is not told apart."""
    x = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
    face = (x, np.diag([0.002] * 6) ** 2)
    miss = 0.05
    overlap = ch.outcome_overlaps(sp.PLANE, [face, None], miss)
    np.testing.assert_allclose(overlap, [[1.0, np.sqrt(miss)], [np.sqrt(miss), 1.0]],
                               atol=1e-12)
    assert ch.expected_information(sp.PLANE, [face, None], [0.5, 0.5], miss) == \
        pytest.approx(-np.log(0.5 + 0.5 * np.sqrt(miss)), rel=1e-9)
    assert ch.expected_information(sp.PLANE, [face, None], [0.5, 0.5], 0.0) == \
        pytest.approx(np.log(2.0), rel=1e-9)
    three = ch.outcome_overlaps(sp.PLANE, [face, None, face], miss)
    assert three[0, 2] == pytest.approx(1.0, abs=1e-12) and three[1, 1] == 1.0
    assert ch.expected_information(sp.PLANE, [None, None], [0.5, 0.5], miss) == 0.0


def bhattacharyya(kind, first, second):
    """exp(-D_B) of the module docstring of april_recognition.choice, computed apart: the
    second observation's Cov(e) carried into the first's frame by ``sp.move_frame``."""
    (xa, ca), (xb, cb) = first, second
    b = sp.binding_matrix(kind)
    d = sp.bound_error(kind, xa, xb)
    carried = sp.move_frame(xb, cb, sp.oplus(sp.ominus(xb), xa))[1]
    s1, s2 = b @ ca @ b.T + pd.noise(kind), b @ carried @ b.T + pd.noise(kind)
    s = (s1 + s2) / 2
    distance = d @ np.linalg.solve(s, d) / 8 + 0.5 * np.log(
        np.linalg.det(s) / np.sqrt(np.linalg.det(s1) * np.linalg.det(s2)))
    return float(np.exp(-distance))


TOP = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
COV_A = np.diag([1e-6, 1e-6, 4e-6, 1e-4, 4e-5, 1e-5])
COV_B = np.diag([2e-6, 1e-6, 1e-6, 2e-5, 1e-4, 3e-5])


@pytest.mark.parametrize("kind", [sp.PLANE, sp.EDGE])
def test_the_gaussian_overlap_is_the_bhattacharyya_coefficient_in_the_first_frame(kind):
    """Two predicted observations 3 cm apart along the first's x, 2 mm and 0.01 rad off:
    the coefficient is exp(-D_B) with the second's covariance carried into the first's
    frame (its angle errors move the first's origin), as computed apart."""
    near = sp.oplus(TOP, [0.03, 0.0, 0.002, 0.0, 0.01, 0.0])
    overlap = ch.gaussian_overlaps(kind, [(TOP, COV_A), (near, COV_B)])
    assert overlap[0, 1] == overlap[1, 0] == pytest.approx(
        bhattacharyya(kind, (TOP, COV_A), (near, COV_B)), rel=1e-9)
    assert overlap[0, 1] < 1.0 and overlap[0, 0] == 1.0


def test_the_gaussian_overlap_weighs_the_distance_and_the_covariances_as_d_b_says():
    """One place, variances 1 and 4 (mm^2, plus the noise) along the normal: D_B is the
    covariance term alone, 1/2 ln(s / sqrt(s1 s2)); one covariance, 2 mm apart along the
    normal: the distance term alone, d^2 / (8 s)."""
    nz = pd.SENSING_STD[sp.PLANE][2] ** 2
    a, b = np.diag([0, 0, 1e-6, 0, 0, 0]), np.diag([0, 0, 4e-6, 0, 0, 0])
    s1, s2 = 1e-6 + nz, 4e-6 + nz
    (_, same_place), _ = ch.gaussian_overlaps(sp.PLANE, [(TOP, a), (TOP, b)])
    assert same_place == pytest.approx(np.sqrt(np.sqrt(s1 * s2) / ((s1 + s2) / 2)), rel=1e-9)
    higher = sp.oplus(TOP, [0, 0, 0.002, 0, 0, 0])
    (_, apart), _ = ch.gaussian_overlaps(sp.PLANE, [(TOP, a), (higher, a)])
    assert apart == pytest.approx(np.exp(-0.002**2 / (8 * s1)), rel=1e-9)


def test_the_batched_informations_are_each_goals_own():
    """``expected_informations`` of several goals is ``expected_information`` of each,
    every pair of seen outcomes (first with second, in their order) in the batch."""
    far = sp.oplus(TOP, [-0.02, 0.01, -0.001, 0.005, 0.0, 0.1])
    near = sp.oplus(TOP, [0.03, 0.0, 0.002, 0.0, 0.01, 0.0])
    goals = [[(TOP, COV_A), (near, COV_B), (far, COV_A)],
             [(TOP, COV_B), None, (near, COV_A)],
             [None, (far, COV_B), (TOP, COV_A)]]
    p = np.array([0.5, 0.3, 0.2])
    batched = ch.expected_informations([sp.PLANE] * 3, goals, p, 0.05)
    one_by_one = [ch.expected_information(sp.PLANE, g, p, 0.05) for g in goals]
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-12)
    assert len(set(np.round(batched, 6))) == 3 and min(batched) > 0.0
    chances = [np.array([1.0, 0.5, 0.2]), np.array([0.9, 0.0, 1.0]), np.ones(3)]
    batched = ch.expected_informations([sp.PLANE] * 3, goals, p, 0.05, chances)
    one_by_one = [ch.expected_information(sp.PLANE, g, p, 0.05, c)
                  for g, c in zip(goals, chances, strict=True)]
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-12)


def test_a_hypothesis_predicts_its_own_goal_and_a_candidate_keeps_its_targets_fields():
    """In ``predictions``, a candidate's own hypothesis predicts the goal itself; the
    candidate made of a target carries its width, span, inset and opening."""
    box = exact("box", POSE)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    (goal, (own, other), chances), = ch.predictions(
        SENSABLE, (box, exact("tall_box", POSE)), [0, 1], [(0, top)])
    assert own is goal and other is not None and other[0][2] > goal[0][2]
    assert chances == pytest.approx([1.0, 1.0])      # exact locations: the beams land
    edge = sn.Target("edge_1", sp.EDGE, np.zeros(6), 0.16, width=0.03, span=0.02,
                     inset=0.015, opening=0.008)
    c = ch.candidate(box, edge, 0.5, ": why")
    assert (c.width, c.span, c.inset, c.opening) == (0.03, 0.02, 0.015, 0.008)
    assert (c.length, c.gain, c.reason) == (0.16, 0.5, "edge edge_1 of box: why")


def test_the_location_information_of_a_feature_is_positive_and_grows_with_uncertainty():
    """1/2 ln det(I + S R^-1): 0 for a known location, more the less it is known."""
    noise = np.diag(pd.SENSING_STD[sp.PLANE] ** 2)
    assert ch.location_information(sp.PLANE, np.zeros((6, 6))) == pytest.approx(0.0, abs=1e-12)
    small = ch.location_information(sp.PLANE, noise)
    large = ch.location_information(sp.PLANE, 100 * noise)
    assert 0.0 < small < large
    assert small == pytest.approx(1.5 * np.log(2.0), rel=1e-9)   # S = R in 3 components


# --- the runner ----------------------------------------------------------------------------

def test_failures_mean_what_their_causes_say():
    assert ev.failure_kind(ob.NOT_FOUND) == ev.MISSED
    assert ev.failure_kind(ob.OUT_OF_RANGE) == ev.MISSED
    assert ev.failure_kind(ob.CONTACT) == ev.FATAL
    assert ev.failure_kind(ob.CONTROLLER_SILENT) == ev.FATAL
    for cause in (ob.OUT_OF_REACH, ob.BAD_GOAL, ob.TIMEOUT, ob.ROBOT_STOPPED, ob.OBSTACLE):
        assert ev.failure_kind(cause) == ev.COULD_NOT_RUN


def test_a_plane_found_square_is_usable_and_a_slanted_one_is_not():
    goal = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
    higher = sp.oplus(goal, [0.01, 0.0, 0.03, 0.0, np.radians(2.0), 0.0])
    slanted = sp.oplus(goal, [0.0, 0.0, 0.0, 0.0, np.radians(20.0), 0.0])
    assert ev.usable(sp.PLANE, higher, goal)
    assert not ev.usable(sp.PLANE, slanted, goal)


def test_an_edge_found_along_the_goals_line_is_usable_either_way_and_a_crossing_one_not():
    """A chamfer's edge found 1.5 cm in from the box's: along the goal's line, as planned
    (its x either way); one at 20 deg to it was met at a slant; a vertex never."""
    goal = sp.oplus(POSE, [0.08, -0.06, 0.06, 0, 0, 0])
    inside = sp.oplus(goal, [0.02, 0.015, 0.0, 0.0, 0.0, np.radians(2.0)])
    reversed_ = sp.oplus(inside, sp.HALF_TURN_Z)
    crossing = sp.oplus(goal, [0.0, 0.0, 0.0, 0.0, 0.0, np.radians(20.0)])
    assert ev.usable(sp.EDGE, inside, goal) and ev.usable(sp.EDGE, reversed_, goal)
    assert not ev.usable(sp.EDGE, crossing, goal)
    assert not ev.usable(sp.VERTEX, goal, goal)


def test_a_plane_met_at_exactly_the_usable_angle_is_usable():
    """The bound is inclusive: a normal turned by USABLE_ANGLE itself (cos exact here) is
    usable, one turned a little more is not."""
    goal = np.zeros(6)
    at = np.array([0.0, 0.0, 0.0, pd.USABLE_ANGLE, 0.0, 0.0])
    assert sp.angles_to_rotation(at[3:])[2, 2] == np.cos(pd.USABLE_ANGLE)
    assert ev.usable(sp.PLANE, at, goal)
    assert not ev.usable(sp.PLANE, at + [0, 0, 0, 1e-6, 0, 0], goal)


def test_a_miss_adds_what_it_sensed_on_the_way_to_the_features_sensed_before():
    """Evidence.missed counts the goal, keeps it as a miss not to try again, and adds its
    by-products (sensed features only) after the features already sensed."""
    first = syn.SensedFeature(sp.PLANE, sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0]),
                              np.eye(6) * 1e-6)
    face = syn.SensedFeature(sp.PLANE, sp.oplus(POSE, [0.05, 0, 0.06, 0, 0, 0]),
                             np.eye(6) * 1e-6)
    goal = sn.Candidate("box", "edge_1", "edge_1", sp.EDGE, POSE, np.eye(6), 0.16, 0.0, "")
    evidence = ev.Evidence()
    evidence.sensed([first])
    evidence.missed(goal, [face, "not a feature"])
    assert evidence.features == [first, face] and evidence.goals == 2
    assert evidence.misses == [goal] and evidence.ruled_out == [goal]


def test_the_weights_are_normalized_with_or_without_misses():
    """``weigh`` returns probabilities summing to 1, in the hypotheses' proportions when
    no goal missed; none for no hypothesis."""
    hypotheses = [Hypothesis("box", sp.oplus(POSE, [d, 0, 0, 0, 0, 0]), np.eye(6) * 1e-8, (),
                             0.0, probability=w) for d, w in ((0.0, 2.0), (1.0, 1.0),
                                                              (2.0, 1.0))]
    p = ev.weigh(hypotheses, ev.outcome_likelihoods(MODELS, hypotheses, ev.Evidence(),
                                                    LIMITS, 0.05))
    np.testing.assert_allclose(p, [0.5, 0.25, 0.25], rtol=1e-15)
    assert len(ev.weigh([], ev.outcome_likelihoods(MODELS, [], ev.Evidence(), LIMITS,
                                                   0.05))) == 0


def test_the_belief_keeps_the_given_order_among_equally_likely_answers():
    """Best first, and hypotheses of equal probability in the order the recognizer gave
    them (a stable sort: 17 answers, every third twice as likely)."""
    hypotheses = [Hypothesis("box", sp.oplus(POSE, [float(i), 0, 0, 0, 0, 0]),
                             np.eye(6) * 1e-8, (), 0.0, probability=2.0 if i % 3 == 0 else 1.0)
                  for i in range(17)]
    kept, p = ev.belief(hypotheses, ev.weigh(hypotheses, np.ones(len(hypotheses))))
    order = [round(sp.oplus(sp.ominus(POSE), h.x)[0]) for h in kept]
    assert order == [i for i in range(17) if i % 3 == 0] + [i for i in range(17) if i % 3]
    assert p.sum() == pytest.approx(1.0) and p[0] == pytest.approx(2 * p[-1])


def test_the_branches_of_one_merged_place_are_one_answer_whatever_the_place_test_says():
    """Two branches of one recognizer hypothesis (parents 0, 0), too far apart for
    ``grouped``'s place test, and another hypothesis: the belief folds the branches into
    one answer, the heavier standing for both with their weight summed and their
    evidence summed as its score; without parents they are two."""
    near = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 1.0)
    far = Hypothesis("box", sp.oplus(POSE, [0.05, 0, 0, 0, 0, 0]), np.eye(6) * 1e-8, (), 2.0,
                     footprint_left_out=True)
    other = Hypothesis("wedge", POSE, np.eye(6) * 1e-8, (), 0.5)
    weights = np.array([0.2, 0.5, 0.3])
    kept, p = ev.belief([near, far, other], weights, [0, 0, 1])
    assert [h.model for h in kept] == ["box", "wedge"] and p == pytest.approx([0.7, 0.3])
    assert kept[0].footprint_left_out and np.array_equal(kept[0].x, far.x)
    assert kept[0].score == pytest.approx(np.logaddexp(1.0, 2.0))
    kept, p = ev.belief([near, far, other], weights)
    assert [h.model for h in kept] == ["box", "wedge", "box"]


def test_a_goals_end_is_taken_as_its_kind_of_evidence(rng):
    """The one mapping the server and the offline loop share: a success adds what it
    sensed; a miss that found a square plane adds it and rules the candidate out; a miss
    weighs down, counts a goal and keeps the face it sensed on the way; a goal that could
    not run only rules its candidate out; a fatal end changes nothing."""
    fp = measured_footprint(MODELS["box"], POSE, rng)

    def fresh():                # by sensing time, the first choice is a plane: the top
        runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE, cost="time")
        return runner, runner.decide().candidate

    top = syn.SensedFeature(sp.PLANE, sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0]),
                            np.eye(6) * 1e-6)
    slanted = syn.SensedFeature(sp.PLANE, sp.oplus(top.x, [0, 0, 0, 0, 0.5, 0]),
                                np.eye(6) * 1e-6)
    runner, c = fresh()
    assert runner.goal_ended(c, None, (), top) == ev.SENSED
    assert (runner.goals, runner.features, runner.evidence.ruled_out) == (1, [top], [])
    runner, c = fresh()
    assert c.kind == sp.PLANE                      # the first choice: a plane
    square = syn.SensedFeature(sp.PLANE, sp.oplus(c.x, [0.01, 0, 0.02, 0, 0, 0]),
                               np.eye(6) * 1e-6)
    assert runner.goal_ended(c, ob.NOT_FOUND, (), square) == ev.MISSED
    assert runner.features == [square] and runner.evidence.misses == []
    assert [(r.model, r.label) for r in runner.evidence.ruled_out] == [(c.model, c.label)]
    runner, c = fresh()
    assert runner.goal_ended(c, ob.NOT_FOUND, (top,), slanted) == ev.MISSED
    assert runner.goals == 1 and runner.features == [top] and len(runner.evidence.misses) == 1
    runner, c = fresh()
    assert runner.goal_ended(c, ob.OUT_OF_REACH, (top,), None) == ev.COULD_NOT_RUN
    assert runner.goals == 0 and runner.features == [] and len(runner.evidence.ruled_out) == 1
    runner, c = fresh()
    before = runner.probabilities.copy()
    assert runner.goal_ended(c, ob.CONTACT, (top,), top) == ev.FATAL
    assert (runner.goals, runner.features, runner.evidence.ruled_out) == (0, [], [])
    np.testing.assert_array_equal(runner.probabilities, before)


def test_a_robot_that_stops_again_at_once_ends_the_recognition(rng):
    """A robot stopped (a singularity, a joint limit) is given the next goal, which could
    move it away; stopped in STOPS_IN_A_ROW goals in a row, it cannot: FATAL. A goal that
    ends otherwise in between starts the count again."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)
    ends = []
    for cause in (ob.ROBOT_STOPPED, ob.OUT_OF_REACH, ob.ROBOT_STOPPED, ob.ROBOT_STOPPED):
        ends.append(runner.goal_ended(runner.decide().candidate, cause))
    assert ev.STOPS_IN_A_ROW == 2
    assert ends == [ev.COULD_NOT_RUN, ev.COULD_NOT_RUN, ev.COULD_NOT_RUN, ev.FATAL]


def test_a_robot_stopped_anew_after_a_motion_of_its_own_is_not_stopped_again(rng):
    """A goal that stops the robot after one of its own motions ended (it got out of
    where the goal before left it, then met another stop) starts the row again: two such
    stops in a row are not fatal; one that stops before (only the motions out of a stop
    and the fingers' had run: SensingEnd.moved False) counts on."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)
    stuck = lp.SensingEnd(ob.ROBOT_STOPPED, "", motions=(rc.LEAVING_LIMITS, "retreat"))
    anew = lp.SensingEnd(ob.ROBOT_STOPPED, "", motions=(rc.LEAVING_LIMITS, "retreat",
                                                        "transfer", "guarded approach"))
    assert not stuck.moved and anew.moved
    assert not lp.SensingEnd(ob.ROBOT_STOPPED, "", motions=(rc.LEAVING, mo.OPENING,
                                                            "retreat")).moved
    ends = [runner.goal_ended(runner.decide().candidate, e.cause, moved=e.moved)
            for e in (stuck, anew, anew, stuck)]
    assert ends == [ev.COULD_NOT_RUN, ev.COULD_NOT_RUN, ev.COULD_NOT_RUN, ev.FATAL]


def test_a_miss_weighs_down_the_hypotheses_that_predicted_a_feature_there(rng):
    """A goal at the tall box's side face, 7 cm up: the tall box predicts a face there,
    the box (6 cm high) none. After it finds nothing, the tall box's weight against the
    box's has fallen by the likelihood of the miss, ``1 - (1 - miss) q`` (q the chance
    of the beams on its face); a goal where no hypothesis predicts a face changes no
    weight."""
    fp = measured_footprint(MODELS["box"], POSE, rng)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE)

    def weights():
        return {h.model: p for h, p in zip(runner.hypotheses, runner.probabilities,
                                           strict=True)}

    before = weights()
    tall = next(h for h in runner.hypotheses if h.model == "tall_box")
    box = next(h for h in runner.hypotheses if h.model == "box")
    side = MODELS["tall_box"].model.face("face_2")
    assert abs(side.normal[2]) < 1e-9                         # a vertical side
    frame = sp.matrix_to_location(side.frame)
    frame = sp.oplus(frame, sp.oplus(sp.ominus(frame), np.r_[side.centroid[:2], 0.07,
                                                              frame[3:]]))
    x, cov = pd.predicted(tall.x, tall.cov, frame)
    span = 0.012                       # the beams' circle 2 cm below the tall box's top
    assert pd.found_by(MODELS["tall_box"], tall, sp.PLANE, x, 0.1, LIMITS, span) is not None
    assert pd.found_by(MODELS["box"], box, sp.PLANE, x, 0.1, LIMITS, span) is None
    q = pd.found_chance(MODELS["tall_box"], tall, sp.PLANE, x, 0.1, LIMITS, span)
    assert 0.9 < q <= 1.0              # the footprint's few mm leave the beams on it
    aside = x.copy()
    aside[:2] += 0.4
    runner.missed(sn.Candidate("tall_box", "face_2", "face_2", sp.PLANE, aside, cov, 0.1,
                               0.0, "", span=span))
    for name, p in weights().items():
        assert p == pytest.approx(before[name], rel=1e-9)
    runner.missed(sn.Candidate("tall_box", "face_2", "face_2", sp.PLANE, x, cov, 0.1, 0.0,
                               "", span=span))
    after = weights()
    ratio = (after["tall_box"] / after["box"]) / (before["tall_box"] / before["box"])
    assert ratio == pytest.approx(1.0 - (1.0 - runner.miss_rate) * q, rel=1e-9)


def test_the_footprints_two_branches_at_one_place_are_weighed_each_by_its_own_chances(rng):
    """The box's top sensed: the footprint trusted and left out put the box at one place,
    one hypothesis of the recognizer with both branches in it. The belief weighs each by
    what it predicts: a plane goal at the box's side, aimed from the trusted branch,
    finds nothing; the footprint's doubt (the null branch's share, grouped under the
    trusted one) grows by the ratio of the miss's likelihoods, the null branch's wider
    place giving the beams less chance on the face."""
    box = MODELS["box"]
    fp = measured_footprint(box, POSE, rng)
    top = box.features[box.index["face_1"]]
    sensed = SensedFeature(sp.PLANE, sp.oplus(POSE, top.x), np.diag(syn.STD[sp.PLANE]**2))
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE)
    runner.sensed([sensed])
    merged = next(h for h in runner.result.hypotheses if h.model == "box")
    trusted, left_out = sorted(merged.branches, key=lambda h: h.footprint_left_out)
    assert not trusted.footprint_left_out and left_out.footprint_left_out
    assert merged.probability == pytest.approx(sum(
        h.probability for h in unmerged_of(runner) if h.model == "box"
        and any(h.score == b.score for b in merged.branches)), rel=1e-9)
    assert [h.model for h in runner.hypotheses].count("box") == 1          # one answer
    doubt = runner.footprint_doubt
    assert 0.0 < doubt < 0.5
    side = box.model.face("face_2")
    frame = sp.matrix_to_location(side.frame)
    frame = sp.oplus(frame, sp.oplus(sp.ominus(frame), np.r_[side.centroid[:2],
                                                              0.03, frame[3:]]))
    x, cov = pd.predicted(trusted.x, trusted.cov, frame)
    span = 0.03
    chances = [pd.found_chance(box, h, sp.PLANE, x, 0.1, LIMITS, span)
               for h in (trusted, left_out)]
    assert chances[0] > 0.9 and chances[1] < chances[0] - 0.1
    runner.missed(sn.Candidate("box", "face_2", "face_2", sp.PLANE, x, cov, 0.1, 0.0, "",
                               span=span))
    miss = [1.0 - (1.0 - runner.miss_rate) * q for q in chances]
    # Only the box predicts the side there: the odds of its null branch against its
    # trusted one grow by the ratio of the miss's likelihoods under them.
    branches = unmerged_of(runner)
    weights = ev.weigh(branches, ev.outcome_likelihoods(MODELS, branches, runner.evidence,
                                                        LIMITS, runner.miss_rate))
    odds = {}
    for h, w in zip(branches, weights, strict=True):
        if h.model == "box":
            odds[h.footprint_left_out] = odds.get(h.footprint_left_out, 0.0) + w
    assert runner.footprint_doubt > doubt
    # The doubt is every null-branch hypothesis's weight, the box's grouped under its
    # trusted branch included (a large part of it).
    assert runner.footprint_doubt == pytest.approx(
        sum(w for h, w in zip(branches, weights, strict=True) if h.footprint_left_out))
    assert odds[True] > 0.25 * runner.footprint_doubt
    before = left_out.score - trusted.score
    assert np.log(odds[True] / odds[False]) - before == pytest.approx(
        np.log(miss[1] / miss[0]), rel=1e-6)


def unmerged_of(runner) -> list:
    from april_recognition.answers import unmerged
    return unmerged(runner.result.hypotheses)[0]


def oracle(model, pose, rng):
    """Sensing as the strategies would do it on the true object: the feature a goal finds
    (on the exact model at ``pose``), observed with the sensing noise; None for nothing."""
    truth = exact(model.name, pose)

    def sense(candidate):
        found = pd.found_by(model, truth, candidate.kind, candidate.x, candidate.length,
                             LIMITS)
        if found is None:
            return None
        std = syn.STD[candidate.kind]
        e = rng.normal(0.0, 1.0, 6) * std
        e[[i for i in range(6) if i not in sp.BOUND_COMPONENTS[candidate.kind]]] = 0.0
        return syn.SensedFeature(candidate.kind, sp.oplus(found[0], e), np.diag(std**2))

    return sense


def recognize_with(runner, sense, rounds: int):
    """Decide and sense (``sense(candidate)``: a feature or None) until the runner
    finishes or ``rounds`` decisions were made; the last decision."""
    for _ in range(rounds):
        decision = runner.decide()
        if isinstance(decision, ac.Finish):
            return decision
        feature = sense(decision.candidate)
        if feature is None:
            runner.missed(decision.candidate)
        else:
            runner.sensed([feature])
    return decision


@pytest.mark.parametrize("name", ["box", "tall_box", "ramp", "chamfered_box"])
def test_active_recognition_finds_the_model_against_a_sensing_oracle(rng, name):
    """From the footprint alone, choosing and sensing (the oracle's observations), the
    runner ends recognized on the true model, within the budget, its location within the
    99.7 % gate of the truth."""
    model = MODELS[name]
    pose = syn.random_resting_pose(rng, support=TABLE)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(model, pose, rng),
                                  TABLE, budget=6)
    decision = recognize_with(runner, oracle(model, pose, rng), 10)
    assert isinstance(decision, ac.Finish) and decision.recognized, decision.message
    assert runner.best.model == name and runner.goals <= 6
    best = runner.best
    nees = min(float(e @ np.linalg.solve(best.cov, e)) for e in (
        sp.oplus(sp.ominus(best.x), sp.matrix_to_location(sp.location_to_matrix(pose) @ s))
        for s, up in zip(model.model.symmetries, model.upright, strict=True) if up))
    assert nees < chi2.ppf(0.997, 6)


def test_same_model_interpretations_at_one_location_are_one_answer():
    cov = np.eye(6) * 1e-6
    a = Hypothesis("box", POSE, cov, ("face_1",), 2.0)
    b = Hypothesis("box", sp.oplus(POSE, [1e-4, 0, 0, 0, 0, 0]), cov, (None,), 1.0)
    c = Hypothesis("box", sp.oplus(POSE, [0.05, 0, 0, 0, 0, 0]), cov, ("face_1",), 0.5)
    d = Hypothesis("ramp", POSE, cov, ("face_1",), 0.5)
    kept, p = ev.grouped([a, b, c, d], np.array([0.4, 0.3, 0.2, 0.1]))
    assert [h is x for h, x in zip(kept, (a, c, d), strict=True)] == [True] * 3
    np.testing.assert_allclose(p, [0.7, 0.2, 0.1])


def test_one_model_in_two_places_nothing_tells_apart_is_recognized_and_said_so(rng):
    """The chamfered box at 0.96 and turned half a turn at 0.04: one model left (1.00 over
    its places), recognized, the message giving both figures; a box at 0.04 instead is
    another model, not recognized; with the budget spent likewise."""
    fp = measured_footprint(MODELS["chamfered_box"], POSE, rng)
    cov = np.diag([0.005**2] * 3 + [0.01**2] * 3)

    def decided(models, budget=6):
        runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE, budget=budget)
        runner.considered = 0                                    # no candidate to sense
        places = (POSE, sp.oplus(POSE, sp.HALF_TURN_Z))
        runner.hypotheses = tuple(Hypothesis(m, x, cov, (), 0.0)
                                  for m, x in zip(models, places, strict=True))
        runner.probabilities = np.array([0.96, 0.04])
        return runner.decide()

    same = decided(("chamfered_box", "chamfered_box"))
    assert same.recognized
    assert "chamfered_box, probability 1.000 over 2 places, the likeliest 0.960" in same.message
    assert "no sensable feature tells its places apart" in same.message
    other = decided(("chamfered_box", "box"))
    assert not other.recognized and other.message.startswith(wording.NOTHING_DISCRIMINATES)
    spent = decided(("chamfered_box", "chamfered_box"), budget=0)
    assert spent.recognized and "before the one place asked" in spent.message
    assert not decided(("chamfered_box", "box"), budget=0).recognized


@pytest.mark.parametrize(("settings", "message"), [
    ({"confidence": 0.0}, "confidence must be in (0, 1), got 0.0"),
    ({"confidence": 1.0}, "confidence must be in (0, 1), got 1.0"),
    ({"cost": "money"}, "cost must be one of goals, time, got 'money'"),
    ({"budget": -1}, "budget must be >= 0, got -1"),
])
def test_settings_out_of_range_are_refused_naming_them(settings, message):
    with pytest.raises(ValueError) as error:
        ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE, **settings)
    assert str(error.value) == message


def test_the_random_choice_is_seeded_with_0_unless_told(rng):
    """Without a seed the random baseline chooses as with seed 0 (and not as with 1)."""
    fp = measured_footprint(MODELS["box"], POSE, rng)

    def first(**seed):
        runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE, choice="random", **seed)
        c = runner.decide().candidate
        return c.model, c.label

    assert first() == first(seed=0) != first(seed=1)


def placed(cov, budget=6, **settings):
    """A runner with one box hypothesis left, probability 1, of covariance ``cov``."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE, budget=budget,
                                  **settings)
    runner.hypotheses = (Hypothesis("box", POSE, cov, (), 0.0),)
    runner.probabilities = np.array([1.0])
    return runner


def test_a_located_hypothesis_is_recognized_naming_it_and_its_precision():
    finish = placed(np.eye(6) * 1e-8).decide()
    assert finish == ac.Finish(True, "recognized: box, probability 1.000, location std "
                                     "0.1 mm, 0.01 deg (asked 10.0 mm, 2.01 deg)")


def test_the_budget_spent_on_a_place_not_yet_precise_is_recognized_before_the_precision():
    loose = np.diag([0.02**2] * 3 + [0.05**2] * 3)
    finish = placed(loose, budget=0).decide()
    assert finish.recognized
    assert finish.message == ("recognized: box, probability 1.000 over 1 places, the "
                              "likeliest 1.000 (location std 20.0 mm, 2.86 deg (asked "
                              "10.0 mm, 2.01 deg)); the feature budget spent (0 goals) "
                              "before the precision asked")


def test_a_location_is_precise_at_the_asked_deviations_themselves():
    """Standard deviations equal to those asked for (powers of 2: exact) are precise; a
    little more in position or in angle is not; a variance rounded a hair below zero
    counts as zero."""
    runner = placed(np.eye(6), position_precision=2.0**-7, angle_precision=2.0**-5)
    at = np.diag([2.0**-14] * 3 + [2.0**-10] * 3)
    assert runner.precise(Hypothesis("box", POSE, at, (), 0.0))
    for i in (0, 5):
        more = at.copy()
        more[i, i] *= 1.0 + 1e-9
        assert not runner.precise(Hypothesis("box", POSE, more, (), 0.0))
    rounded = np.diag([1e-8, -1e-20, 1e-8, 1e-6, 1e-6, -1e-20])
    assert runner.precise(Hypothesis("box", POSE, rounded, (), 0.0))


def test_the_precision_is_judged_from_the_features_alone_when_asked_and_says_so():
    """A place the footprint makes precise and the features alone do not: precise
    judging from all (the default), not from the features (``precision_from``), whose
    text gives the features' deviations; and a locating goal is then sought."""
    fused = np.eye(6) * 1e-8
    loose = np.diag([1e-8, 0.5**2, 1e-8, 1e-8, 1e-8, 0.3**2])          # y and yaw unfixed
    hyp = Hypothesis("box", POSE, fused, (), 0.0, sensed_cov=loose)
    for precision_from, precise in (("all", True), ("features", False)):
        runner = placed(fused, precision_from=precision_from)
        runner.hypotheses = (hyp,)
        assert runner.precise(hyp) is precise
        assert runner.precision_text(hyp).startswith(
            "location std 0.1 mm" if precise else
            "location std by the features 500.0 mm, 17.19 deg")
        decision = runner.decide()
        assert isinstance(decision, ac.Finish if precise else ac.Sense), decision
        if not precise:           # a goal on the box that fixes what the features leave
            assert decision.candidate.model == "box" and "narrows the location" in \
                decision.candidate.reason
    with pytest.raises(ValueError, match="precision_from must be one of features, all"):
        ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE, precision_from="vision")


def test_a_doubted_footprint_has_the_precision_judged_from_the_features_and_no_answer():
    """A place the footprint makes precise and the features alone do not (y and yaw
    unfixed), judged from all (the default). With the footprint's doubt (set here) at
    0.3 or 0.5, not over DOUBTED, it is recognized. At 0.7 the precision is the features'
    and the text says so. With a goal left, a locating goal is sought. With none left, or
    with the budget spent (on one place or two), the end is not recognized: it is not
    located, and it names the footprint."""
    fused = np.eye(6) * 1e-8
    loose = np.diag([1e-8, 0.5**2, 1e-8, 1e-8, 1e-8, 0.3**2])
    hyp = Hypothesis("box", POSE, fused, (), 0.0, sensed_cov=loose)
    runner = placed(fused)
    runner.hypotheses = (hyp,)
    for share in (0.3, 0.5):                                       # DOUBTED: over 0.5
        runner.footprint_doubt = share
        assert not runner.doubted and runner.decide().recognized
    # Not doubted, nothing left to sense, short of the precision even with the footprint:
    # recognized, saying nothing narrows the location further.
    stuck = placed(np.eye(6) * 0.1)
    stuck.footprint_doubt, stuck.candidates = 0.5, list
    finish = stuck.decide()
    assert finish.recognized and finish.stuck and finish.message.endswith(
        "; no sensable feature narrows the location further")
    runner.footprint_doubt = 0.7
    assert runner.doubted and runner.by_features and not runner.precise(hyp)
    assert runner.precision_text(hyp).startswith("location std by the features 500.0 mm")
    decision = runner.decide()
    assert isinstance(decision, ac.Sense) and "narrows the location" in \
        decision.candidate.reason
    doubt = ("; the sensed features alone do not fix its location; the vision's "
             "footprint disagrees with the sensed features: a gross error of the vision, "
             "probability 0.70")
    runner.candidates = list                                   # nothing left to sense
    finish = runner.decide()
    assert not finish.recognized and finish.stuck
    assert finish.message.startswith("not located: box, probability 1.000, location std "
                                     "by the features 500.0 mm") and \
        finish.message.endswith(doubt)
    spent = placed(fused, budget=0)
    spent.hypotheses, spent.footprint_doubt = (hyp,), 0.7
    finish = spent.decide()
    assert not finish.recognized and not finish.stuck
    assert finish.message.startswith("not located: box, probability 1.000 over 1 places")
    assert finish.message.endswith(doubt)
    # The budget spent on two places of the box, doubted: not located; not doubted, the
    # model recognized over its places.
    other = replace(hyp, x=sp.oplus(POSE, [0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2]))
    spent.hypotheses, spent.probabilities = (hyp, other), np.array([0.6, 0.4])
    finish = spent.decide()
    assert not finish.recognized and finish.message.startswith(
        "not located: box, probability 1.000 over 2 places")
    assert finish.message.endswith(doubt)
    spent.footprint_doubt = 0.3
    finish = spent.decide()
    assert finish.recognized and finish.message.startswith(
        "recognized: box, probability 1.000 over 2 places")
    # Two places of the box that nothing tells apart: not located either.
    runner.hypotheses, runner.probabilities = (hyp, other), np.array([0.6, 0.4])
    finish = runner.decide()
    assert not finish.recognized and finish.stuck
    assert finish.message.startswith("not located: box, probability 1.000 over 2 places")
    # Precise from the features: recognized, doubt or not.
    runner.hypotheses = (replace(hyp, sensed_cov=fused),)
    runner.probabilities = np.array([1.0])
    assert runner.decide().recognized


def test_an_answer_that_takes_the_footprint_for_a_gross_error_says_how_far_off_it_is():
    """The footprint 30 mm off along x and 3 deg in yaw from where a hypothesis of the
    footprint's null branch puts the L block (its footprint's centroid 5 cm off its
    frame's origin): its answer says so; one that trusts it, not."""
    model = MODELS["l_block"].model
    origin = sp.oplus(POSE, [*model.footprint_origin[:2], 0.0, 0.0, 0.0, 0.0])
    off = Footprint(origin[0] + 0.03, origin[1], POSE[5] + np.radians(3.0), FOOTPRINT_COV)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, off, TABLE)
    left_out = Hypothesis("l_block", POSE, np.eye(6) * 1e-8, (), 0.0,
                          footprint_left_out=True)
    runner.hypotheses, runner.probabilities = (left_out,), np.array([1.0])
    finish = runner.decide()
    assert finish.recognized and finish.message.endswith(
        "; the vision's footprint taken for a gross error: it is 30 mm, 3.0 deg from where "
        "the sensed features put the object")
    assert runner.footprint_text(replace(left_out, footprint_left_out=False)) == ""


def test_an_end_without_an_answer_names_a_footprint_the_belief_holds_a_gross_error():
    """Budget spent with the footprint's doubt (set here) at 0.7: the end says the
    footprint disagrees with the sensed features; at 0.3, it says nothing of it (the
    threshold of ``doubt_text``; the doubt's own sum is tested with the branches)."""
    fp = measured_footprint(MODELS["box"], POSE, np.random.default_rng(3))
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE, budget=0)
    trusted = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0)
    left_out = Hypothesis("tall_box", POSE, np.eye(6) * 1e-8, (), 0.0,
                          footprint_left_out=True)
    for share, said in ((0.7, True), (0.3, False)):
        runner.hypotheses = (left_out, trusted)
        runner.probabilities = np.array([share, 1.0 - share])
        runner.footprint_doubt = share
        finish = runner.decide()
        assert not finish.recognized
        assert finish.message.startswith("feature budget spent (0 goals)")
        assert finish.message.endswith(
            f"; the vision's footprint disagrees with the sensed features: a gross error of "
            f"the vision, probability {share:.2f}") is said
    # Nothing sensable discriminates: the same words.
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE)
    runner.hypotheses, runner.probabilities = (left_out, trusted), np.array([0.7, 0.3])
    runner.footprint_doubt = 0.7
    runner.candidates = list
    finish = runner.decide()
    assert finish.message.startswith("no sensable feature discriminates") and \
        finish.message.endswith("gross error of the vision, probability 0.70")


def test_no_hypothesis_left_is_not_recognized():
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE)
    runner.hypotheses, runner.probabilities = (), np.zeros(0)
    finish = runner.decide()
    assert finish.recognized is False and finish.message.startswith(wording.NO_HYPOTHESIS)


def test_one_hypothesis_left_but_loose_is_located_by_the_most_informative_goal(rng):
    """The box alone (probability 1) known to 2 cm: the next goal is the box's target
    whose observation carries the most location information per cost (to the tie
    tolerance ch.TIE), its covariance the hypothesis's carried to the target, its gain
    those nats."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)
    loose = Hypothesis("box", POSE, np.diag([0.02**2] * 3 + [0.05**2] * 3), (), 0.0)
    runner.hypotheses, runner.probabilities = (loose,), np.array([1.0])
    c = runner.decide().candidate
    target = next(t for t in sn.targets(MODELS["box"], LIMITS) if t.label == c.label)
    x, cov = pd.predicted(loose.x, loose.cov, target.frame)
    np.testing.assert_allclose(c.x, x, atol=1e-12)
    np.testing.assert_allclose(c.cov, cov, atol=1e-15)
    assert c.gain == pytest.approx(ch.location_information(c.kind, cov)) and c.gain > ch.NEGLIGIBLE
    assert "the one hypothesis left" in c.reason
    gains = [ch.location_information(t.kind, pd.predicted(loose.x, loose.cov, t.frame)[1])
             / ch.COST[t.kind] for t in sn.targets(MODELS["box"], LIMITS)]
    assert max(gains) * (1 - ch.TIE) <= c.gain / ch.COST[c.kind] <= max(gains)


def test_a_failed_goal_rules_out_the_same_goal_for_every_hypothesis_and_no_other(rng):
    """After a goal could not run, no candidate of any hypothesis is the same goal (its
    kind, within SAME_PLACE and about its direction: it would end the same); every other
    candidate stays."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)

    def goals():                        # each hypothesis's (its index) targets, placed
        return [(k, t.label, t.kind, sp.oplus(runner.hypotheses[k].x, t.frame))
                for k, t in runner.candidates()]

    before = goals()
    c = runner.decide().candidate
    runner.could_not_run(c)
    after = {(k, label) for k, label, _, _ in goals()}
    same = {(k, label) for k, label, kind, x in before if ch.same_goal(c.kind, c.x, kind, x)}
    assert len(same) > 1 and not same & after           # the goal, for two hypotheses
    assert {(k, label) for k, label, _, _ in before} - same == after
    assert len(after) > 0


def test_two_goals_are_one_at_one_place_about_one_direction():
    """Of one kind, within 2 cm and 20 deg (an edge either way): one goal; another kind,
    3 cm apart, or a normal turned 30 deg: two."""
    x = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
    assert ch.same_goal(sp.PLANE, x, sp.PLANE, sp.oplus(x, [0.01, 0.005, 0, 0, 0, 1.0]))
    assert not ch.same_goal(sp.PLANE, x, sp.EDGE, x)
    assert not ch.same_goal(sp.PLANE, x, sp.PLANE, sp.oplus(x, [0.03, 0, 0, 0, 0, 0]))
    assert not ch.same_goal(sp.PLANE, x, sp.PLANE, sp.oplus(x, [0, 0, 0, np.radians(30), 0,
                                                                0]))
    assert ch.same_goal(sp.EDGE, x, sp.EDGE, sp.oplus(x, sp.HALF_TURN_Z))   # either way
    assert not ch.same_goal(sp.PLANE, x, sp.PLANE, sp.oplus(x, sp.HALF_TURN_X))  # facing away


def test_the_reason_names_the_best_hypothesiss_rivals_not_itself(rng):
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)
    cov = np.diag([0.005**2] * 3 + [0.01**2] * 3)
    runner.hypotheses = (Hypothesis("box", POSE, cov, (), 0.0),
                         Hypothesis("tall_box", POSE, cov, (), 0.0))
    runner.probabilities = np.array([0.6, 0.4])
    c = runner.decide().candidate
    assert "the best's rivals tall_box (0.40)" in c.reason
    assert "box (0.60)" not in c.reason
    h = -0.6 * np.log(0.6) - 0.4 * np.log(0.4)                # their entropy, said too
    assert f"expected of the {h:.2f} of their uncertainty" in c.reason


def test_the_fixed_choice_takes_the_first_candidate_and_the_random_one_any_by_its_seed(rng):
    """The baselines of the information-driven choice: ``fixed`` senses the first
    candidate of the hypotheses' targets, ``random`` any of them, the same for one seed
    and not always the same over seeds."""
    model = MODELS["box"]
    footprint = measured_footprint(model, syn.random_resting_pose(rng, support=TABLE), rng)

    def first_choice(choice, seed=0):
        runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, footprint, TABLE, choice=choice,
                                      seed=seed)
        decision = runner.decide()
        assert isinstance(decision, ac.Sense), decision
        c = decision.candidate
        found = [(runner.hypotheses[k].model, t.feature) for k, t in runner.candidates()]
        return (c.model, c.feature), found, c.reason

    chosen, found, reason = first_choice("fixed")
    assert len(found) > 3 and chosen == found[0] and reason.endswith("the fixed choice")
    randoms = {first_choice("random", seed)[0] for seed in range(12)}
    assert randoms <= set(found) and len(randoms) > 1
    assert first_choice("random", 5)[0] == first_choice("random", 5)[0]
    informed, _, reason = first_choice("information")
    assert "tells the most about the" in reason and " nats expected of the " in reason
    assert informed in found


def test_an_unknown_choice_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match="choice must be one of information, fixed, random"):
        ac.ActiveRecognition(RECOGNIZER, SENSABLE, choice="greedy")


@pytest.mark.parametrize("choice", ["fixed", "random"])
def test_the_baseline_choices_still_recognize_against_the_oracle(rng, choice):
    """The baselines change only what is sensed next, not when a model is recognized: with
    budget enough, the tall box is recognized as itself."""
    model = MODELS["tall_box"]
    pose = syn.random_resting_pose(rng, support=TABLE)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(model, pose, rng),
                                  TABLE, budget=20, choice=choice, seed=3)
    decision = recognize_with(runner, oracle(model, pose, rng), 25)
    assert isinstance(decision, ac.Finish) and decision.recognized, decision.message
    assert runner.best.model == "tall_box"


# --- what a recognition says --------------------------------------------------------------

def test_the_precision_text_gives_the_largest_position_and_angle_deviations():
    """The largest position std (mm) over x, y, z alone and the largest angle std (deg)
    over the three angles, against those asked; a variance a hair below zero is 0."""
    cov = np.diag([0.1**2, 1e-6, -1e-20, 0.2**2, 0.01**2, 0.02**2])
    text = wording.precision_text(cov, 0.1, 0.035)
    assert text == "location std 100.0 mm, 11.46 deg (asked 100.0 mm, 2.01 deg)"
    rounded = np.diag([-1e-20] * 3 + [1e-4] * 3)
    assert wording.precision_text(rounded, 0.01, 0.035).startswith("location std 0.0 mm, 0.57 deg")


def test_the_state_names_the_first_four_hypotheses_and_counts_them_all():
    hypotheses = [exact(name, POSE) for name in ("box", "tall_box", "ramp", "block", "wedge")]
    p = np.array([0.4, 0.3, 0.15, 0.1, 0.05])
    assert wording.state(hypotheses, p) == ("5 hypotheses left (box 0.40, tall_box 0.30, "
                                            "ramp 0.15, block 0.10)")
    assert wording.state(hypotheses[:1], p[:1]) == "1 hypotheses left (box 0.40)"
    with pytest.raises(ValueError):                 # a probability for each hypothesis
        wording.state(hypotheses[:3], p[:2])


def test_the_informative_reason_names_the_rivals_or_none():
    """Up to three rivals of the best, with their probabilities; alone, 'none'."""
    hypotheses = [exact(name, POSE) for name in ("box", "tall_box", "ramp", "block", "wedge")]
    p = np.array([0.4, 0.3, 0.15, 0.1, 0.05])
    reason = wording.informative_reason(hypotheses, p, 1, 0.5, 1.2)
    assert reason == (" (probability 0.30) tells the most about the 5 hypotheses for its "
                      "cost: 0.50 nats expected of the 1.20 of their uncertainty; the "
                      "best's rivals tall_box (0.30), ramp (0.15), block (0.10)")
    alone = wording.informative_reason(hypotheses[:1], p[:1], 0, 0.1, 0.0)
    assert alone.endswith("of their uncertainty; the best's rivals none")


# --- the loop the server and the offline recognition drive ---------------------------------

def test_the_loop_sends_one_goal_at_a_time_and_keeps_each_goals_record(rng):
    """A tall box answered by the sensing oracle: each request carries its candidate, the
    standoff and the sensing timeout; ``next`` refuses a second goal while one is in
    flight and ``ended`` one that was not asked; each end is kept as a record with its
    evidence kind and its outcome in words, until the loop finishes recognized."""
    model = MODELS["tall_box"]
    pose = syn.random_resting_pose(rng, support=TABLE)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(model, pose, rng),
                                  TABLE)
    loop = lp.RecognitionLoop(runner, 0.05, 42.0)
    oracle = syn.SensingOracle(model, pose, LIMITS, rng)
    with pytest.raises(RuntimeError, match="no goal in flight"):
        loop.ended(lp.SensingEnd("", "sensed"))
    request = loop.next()
    assert isinstance(request, lp.GoalRequest)
    assert (request.standoff, request.timeout) == (0.05, 42.0)
    kind = sp.KIND_NAMES[request.candidate.kind]
    assert request.text == f"{kind} {request.candidate.label} of {request.candidate.model}"
    with pytest.raises(RuntimeError, match="the goal in flight has not ended"):
        loop.next()
    while isinstance(request, lp.GoalRequest):
        end = oracle(request)
        record = loop.ended(end)
        assert record.candidate is request.candidate and record.end is end
        assert record.status == (ev.SENSED if not end.cause else ev.MISSED)
        assert record.outcome.startswith(f"{request.text}: {record.status}")
        assert (end.message in record.outcome) == bool(end.cause)
        request = loop.next()
    assert isinstance(request, ac.Finish) and request.recognized, request.message
    assert loop.next() is request and loop.finish is request
    assert [r.candidate for r in loop.records] and runner.goals == len(loop.records)


def test_a_goal_that_ended_is_evidence_on_its_own_candidate(rng):
    """A miss and a goal that could not run are kept against the candidate sent (a miss
    weighs, both rule it out); a second ``next`` while a goal is in flight is refused in
    so many words."""
    fp = measured_footprint(MODELS["box"], POSE, rng)
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE)
    loop = lp.RecognitionLoop(runner, 0.05, 120.0)
    first = loop.next()
    with pytest.raises(RuntimeError) as error:
        loop.next()
    assert str(error.value) == "the goal in flight has not ended"
    record = loop.ended(lp.SensingEnd(ob.NOT_FOUND, "feature not found: no surface"))
    assert record.status == ev.MISSED
    assert runner.evidence.misses == [first.candidate] == runner.evidence.ruled_out
    second = loop.next()
    assert loop.ended(lp.SensingEnd(ob.OUT_OF_REACH, "out of reach")).status == \
        ev.COULD_NOT_RUN
    assert runner.evidence.ruled_out == [first.candidate, second.candidate]


def test_a_fatal_end_finishes_the_loop_naming_it(rng):
    """A contact ends the recognition at once: the record is FATAL, the loop's Finish
    is not recognized and quotes the sensing goal's message, and it stays finished."""
    fp = measured_footprint(MODELS["box"], POSE, rng)
    loop = lp.RecognitionLoop(ac.ActiveRecognition(RECOGNIZER, SENSABLE, fp, TABLE), 0.05,
                              120.0)
    loop.next()
    record = loop.ended(lp.SensingEnd(ob.CONTACT, "contact: the gripper touched the box"))
    assert record.status == ev.FATAL
    assert record.outcome.endswith("fatal (contact: the gripper touched the box)")
    finish = loop.next()
    assert finish == ac.Finish(False, "the cell stopped: contact: the gripper touched the "
                                      "box")
    assert loop.next() is finish and len(loop.records) == 1


def test_the_sensing_oracle_finds_what_a_goal_would_find_on_the_true_object(rng):
    """On the box, a goal at its top finds the top, observed with the plane's noise in its
    bound components only; a goal 10 cm above it finds nothing, said NOT_FOUND."""
    oracle = syn.SensingOracle(MODELS["box"], POSE, LIMITS, rng)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    at = sp.oplus(POSE, top.frame)
    end = oracle.sense(sp.PLANE, at, top.length)
    assert end.cause == "" and end.feature.kind == sp.PLANE
    e = sp.bound_error(sp.PLANE, at, end.feature.x)
    assert np.all(np.abs(e) < 5 * syn.STD[sp.PLANE][list(sp.BOUND_COMPONENTS[sp.PLANE])])
    np.testing.assert_array_equal(end.feature.cov, np.diag(syn.STD[sp.PLANE] ** 2))
    above = sp.oplus(at, [0, 0, 0.10, 0, 0, 0])
    missed = oracle.sense(sp.PLANE, above, top.length)
    assert missed.cause == ob.NOT_FOUND and missed.feature is None
    assert missed.message.startswith(ob.NOT_FOUND)


def test_a_face_tilted_past_what_the_strategies_sense_is_predicted_missed():
    """A goal on the box's top (normal up): on the box it finds the top; on the ramp at
    the same place it meets the slope, 20.6 deg from up, past the 15.5 deg a pair 72 mm
    apart senses (a 2 cm step between its beams): nothing found. The same goal turned
    onto the slope's normal finds it."""
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    goal = sp.oplus(POSE, top.frame)
    assert LIMITS.tilt(0.072) == pytest.approx(np.arctan2(0.02, 0.072))
    assert pd.found_by(MODELS["box"], exact("box", POSE), sp.PLANE, goal, 0.1, LIMITS)
    assert pd.found_by(MODELS["ramp"], exact("ramp", POSE), sp.PLANE, goal, 0.1,
                       LIMITS) is None
    slope = MODELS["ramp"].model.face("face_1")
    onto = sp.oplus(POSE, sp.matrix_to_location(slope.frame))
    seen = pd.found_by(MODELS["ramp"], exact("ramp", POSE), sp.PLANE, onto, 0.1, LIMITS)
    assert seen is not None
    assert sp.angles_to_rotation(seen[0][3:])[:, 2] @ \
        sp.angles_to_rotation(onto[3:])[:, 2] == pytest.approx(1.0)
    many = pd.found_by_many(MODELS["ramp"], exact("ramp", POSE), sp.PLANE,
                            np.array([goal, onto]), [0.1, 0.1], LIMITS)
    assert many[0] is None and np.allclose(many[1][0], seen[0])


def test_first_best_takes_the_first_rate_within_the_tie_tolerance_of_the_largest():
    """Rates within TIE of the largest tie, and the first of them wins; one just beyond
    the tolerance loses; no rate above 0 is no choice."""
    top = 2.0
    assert ch.first_best([1.0, top * (1 - ch.TIE / 2), top]) == 1
    assert ch.first_best([1.0, top * (1 - 2 * ch.TIE), top]) == 2
    assert ch.first_best([0.0, 0.0]) is None and ch.first_best([]) is None


@pytest.mark.parametrize("kind", [sp.PLANE, sp.EDGE])
def test_a_feature_met_past_the_usable_slant_is_predicted_missed_as_the_evidence_counts_it(
        kind):
    """A goal for the box's top (or a top edge) turned about its own x (a plane; about its
    y, an edge: its line turns) a little under USABLE_ANGLE still finds the feature, and
    the evidence would take it; a little over, the prediction is a miss, as the evidence
    counts a feature met at that slant (ev.usable), though the pair could sense the face
    (within LIMITS.tilt of a narrow pair)."""
    target = next(t for t in SENSABLE.targets["box"] if t.kind == kind)
    goal = sp.oplus(POSE, target.frame)
    axis = 0 if kind == sp.PLANE else 2
    span = 0.013
    assert LIMITS.tilt(span) > pd.USABLE_ANGLE + np.radians(2)
    for angle, found in ((pd.USABLE_ANGLE - np.radians(1), True),
                         (pd.USABLE_ANGLE + np.radians(1), False)):
        turn = np.zeros(6)
        turn[3 + axis] = angle
        tilted = sp.oplus(goal, turn)
        seen = pd.found_by(MODELS["box"], exact("box", POSE), kind, tilted, target.length,
                           LIMITS, span)
        assert (seen is not None) == found, np.degrees(angle)
        if found:
            assert ev.usable(kind, seen[0], tilted)


@pytest.mark.parametrize("cause", [ob.OUT_OF_REACH, ob.ROBOT_STOPPED, ob.BAD_GOAL])
def test_a_goal_out_of_the_robots_reach_rules_out_goals_about_as_oriented_near_it(rng, cause):
    """After a goal could not run for the robot's reach (out of reach, the robot stopped
    at a limit), no candidate of its kind about its direction within REACH_RADIUS of it is
    left, for any hypothesis; those farther, or of another direction, stay. A goal that
    failed otherwise (a bad goal) rules out the same goal only (``same_goal``)."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, measured_footprint(MODELS["box"], POSE,
                                                                         rng), TABLE)

    def goals():
        return {(k, t.label): (t.kind, sp.oplus(runner.hypotheses[k].x, t.frame))
                for k, t in runner.candidates()}

    before = goals()
    c = runner.decide().candidate
    runner.could_not_run(c, cause)
    after = goals()
    reach = cause in ev.REACH_CAUSES
    radius = ch.REACH_RADIUS if reach else ch.SAME_PLACE
    near = {key for key, (kind, x) in before.items() if ch.same_goal(c.kind, c.x, kind, x,
                                                                      radius)}
    assert set(after) == set(before) - near
    same = {key for key, (kind, x) in before.items() if ch.same_goal(c.kind, c.x, kind, x)}
    assert len(near) > len(same) if reach else near == same
    assert runner.evidence.unreachable == ([c] if reach else [])


def test_an_edge_goal_is_one_whatever_face_it_approaches_along_its_line():
    """Two edge goals on one line, one of them turned a quarter turn about it (another
    face approached): the same goal, since an edge's line is what makes it one."""
    x = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
    turned = sp.oplus(x, [0, 0, 0, np.pi / 2, 0, 0])
    assert ch.same_goal(sp.EDGE, x, sp.EDGE, turned)
    assert not ch.same_goal(sp.EDGE, x, sp.EDGE, sp.oplus(x, [0, 0, 0, 0, 0, np.pi / 2]))


def test_a_feature_is_sensed_there_only_of_the_goals_kind_at_its_place():
    """A plane sensed where a plane goal would sense it: sensed there; the same frame as
    an edge goal, or the plane 5 cm off along its normal: not."""
    place = sp.oplus(POSE, [0, 0, 0.06, 0, 0, 0])
    plane = SensedFeature(sp.PLANE, place, np.diag([1e-6] * 6))
    assert ch.sensed_there([plane], sp.PLANE, place)
    assert not ch.sensed_there([plane], sp.EDGE, place)
    assert not ch.sensed_there([plane], sp.PLANE, sp.oplus(place, [0, 0, 0.05, 0, 0, 0]))
    # On the same plane, within 2 cm of the spot: sensed there; 4 cm off: a spot to sense
    # (the face may not be there, an L block's notch).
    assert ch.sensed_there([plane], sp.PLANE, sp.oplus(place, [0.015, 0, 0, 0, 0, 0]))
    assert not ch.sensed_there([plane], sp.PLANE, sp.oplus(place, [0.04, 0, 0, 0, 0, 0]))
    # An edge along the same line anywhere: sensed there (its place along is not bound).
    edge = SensedFeature(sp.EDGE, place, np.diag([1e-6] * 6))
    assert ch.sensed_there([edge], sp.EDGE, sp.oplus(place, [0.04, 0, 0, 0, 0, 0]))


def test_a_paired_faces_other_spots_come_last_and_its_edges_not_at_all():
    """Of a hypothesis's targets, a face already paired keeps its other spots as
    candidates, after every target not paired; a paired edge is no candidate."""
    box = exact("box", POSE)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    sensed_top = SensedFeature(sp.PLANE, sp.oplus(POSE, top.frame), np.eye(6) * 1e-8)
    edge = next(t for t in SENSABLE.targets["box"] if t.kind == sp.EDGE)
    paired = replace(box, pairings=("face_1", edge.feature))
    evidence = ev.Evidence()
    evidence.features.append(sensed_top)
    found = ch.candidates(SENSABLE, (paired,), np.array([1.0]), evidence, 1)
    labels = [t.label for _, t in found]
    assert edge.feature not in [t.feature for _, t in found]
    spots = [i for i, (_, t) in enumerate(found) if t.feature == "face_1"]
    others = [i for i, (_, t) in enumerate(found) if t.feature != "face_1"]
    assert spots and others and max(others) < min(spots), labels
    assert "face_1" not in labels                   # its first spot: sensed there


def test_an_edge_goal_is_checked_where_it_moves_along_its_face():
    """``edge_ends``: an edge goal's two places along its face, ``end_margin`` in from
    each end at the face's inset, as plane goals of its span; none for a plane goal."""
    edge = next(t for t in SENSABLE.targets["box"] if t.kind == sp.EDGE)
    top = next(t for t in SENSABLE.targets["box"] if t.kind == sp.PLANE)
    goals = np.array([sp.oplus(POSE, top.frame), sp.oplus(POSE, edge.frame)])
    frames, targets_, index = sd.edge_ends([top, edge], goals, LIMITS)
    assert list(index) == [1, 1] and all(t.kind == sp.PLANE for t in targets_)
    assert all(t.span == edge.span for t in targets_)
    local = [sp.oplus(sp.ominus(goals[1]), f) for f in frames]
    np.testing.assert_allclose([x[:3] for x in local],
                               [[LIMITS.end_margin, edge.inset, 0.0],
                                [edge.length - LIMITS.end_margin, edge.inset, 0.0]],
                               atol=1e-12)
    assert len(sd.edge_ends([top], goals[:1], LIMITS)[0]) == 0


def test_an_l_blocks_edges_are_sensed_along_a_stretch_with_room_for_the_pair():
    """The L block's outer edges, whose middles are where its top narrows, are targets
    along the longest stretch from an end whose face has room for the pair at its inset
    (at its middle and both end margins), within the edge."""
    model = MODELS["l_block"]
    edges = [t for t in SENSABLE.targets["l_block"] if t.kind == sp.EDGE]
    assert {t.feature for t in edges} >= {"edge_6_7", "edge_6_11"}
    for t in edges:
        e = model.model.edges[[x.name for x in model.model.edges].index(t.feature)]
        assert t.length <= e.length + 1e-9
        assert t.length >= t.span + 2 * LIMITS.end_margin
        face = rm.upper_face(model.model, e)
        for along in (LIMITS.end_margin, t.length / 2, t.length - LIMITS.end_margin):
            point = sp.oplus(t.frame, [along, t.inset, 0, 0, 0, 0])[:3]
            assert face.room(point) >= t.span / 2 + LIMITS.margin - 1e-6, (t.feature, along)


def test_a_goal_over_another_hypothesis_is_safe_with_its_beams_on_a_face_of_it():
    """``_straddling``: a plane goal whose beams all land on another hypothesis's face,
    the fingers' circle partly past it, is sent; one whose beams fall partly past another
    hypothesis's object, its fingers over it, is not (the approach would go on down
    beside a face under the fingers); on the goal's own hypothesis, partly past is
    blocked either way."""
    block = exact("block", POSE)
    top = next(t for t in SENSABLE.targets["block"] if t.feature == "face_1")
    narrow = replace(top, span=0.02)
    place = sp.oplus(POSE, top.frame)
    reasons = sd.straddle_reasons(MODELS["block"], block, [narrow] * 2,
                                  np.array([sp.oplus(place, [0, 0.03 - d, 0, 0, 0, 0])
                                            for d in (0.012, 0.004)]), LIMITS)
    partial, _, _, beams_on = reasons
    assert list(partial) == [True, True] and list(beams_on) == [True, False]
    for d, sent in ((0.012, True), (0.004, False)):
        goal = sp.oplus(place, [0, 0.03 - d, 0, 0, 0, 0])[None]
        other = ch._straddling(SENSABLE, (exact("box", sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0])),
                                          block), np.array([0.5, 0.5]), [narrow], goal,
                               np.array([0]))
        assert bool(other[0]) is not sent, d
        own = ch._straddling(SENSABLE, (block,), np.array([1.0]), [narrow], goal,
                             np.array([0]))
        assert own[0], d


def test_a_feature_that_may_not_be_there_tells_less_and_a_sure_miss_tells_all():
    """A hypothesis whose face the beams land on with chance q is "nothing" with
    ``1 - (1 - miss) q``: against one that predicts nothing there, a sure face tells all
    but what a miss hides, a half-sure one less, and one never there nothing."""
    p = np.array([0.5, 0.5])
    seen = [(TOP, COV_A), None]

    def told(q):
        return ch.expected_information(sp.PLANE, seen, p, 0.05, np.array([q, 1.0]))

    sure, half, never = told(1.0), told(0.5), told(0.0)
    assert sure == pytest.approx(ch.expected_information(sp.PLANE, seen, p, 0.05))
    assert sure > half > never
    assert never == pytest.approx(0.0, abs=1e-12)
    overlap = ch.outcome_overlaps(sp.PLANE, seen, 0.05, chances=np.array([0.5, 1.0]))
    nothing = 1.0 - 0.95 * 0.5                 # the first's chance of "nothing"
    assert overlap[0, 1] == pytest.approx(np.sqrt(nothing), rel=1e-12)


def test_the_beams_land_on_a_face_with_the_chance_its_room_leaves_them():
    """A plane goal's chance of its face: the normal probability that the spot's room
    on it (its distance in from the boundary) is at least half the span, the spot's
    place known to the hypothesis's covariance; past CHANCE_FLOOR, nothing."""
    box = exact("box", POSE)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    middle = sp.oplus(POSE, top.frame)
    room_y = 0.06                                       # the box's top is 12 cm across y
    span = 0.02
    for std, edge_room in ((0.004, 0.012), (0.004, 0.010), (0.004, 0.006)):
        loose = Hypothesis("box", POSE, np.diag([std, std, 1e-4, 1e-5, 1e-5, 1e-5]) ** 2,
                           (), 0.0)
        goal = sp.oplus(middle, [0.0, room_y - edge_room, 0.0, 0.0, 0.0, 0.0])
        q = pd.found_chance(MODELS["box"], loose, sp.PLANE, goal, 0.04, LIMITS, span)
        expected = float(ndtr((edge_room - span / 2) / std))
        assert q == pytest.approx(expected, abs=2e-3)
        found = pd.found_by(MODELS["box"], loose, sp.PLANE, goal, 0.04, LIMITS, span)
        assert (found is not None) == (expected >= pd.CHANCE_FLOOR)
    # Known exactly, the beams are on the face or not.
    inside = sp.oplus(middle, [0.0, room_y - 0.012, 0.0, 0.0, 0.0, 0.0])
    assert pd.found_chance(MODELS["box"], box, sp.PLANE, inside, 0.04, LIMITS,
                           span) == pytest.approx(1.0)
    over = sp.oplus(middle, [0.0, room_y - 0.008, 0.0, 0.0, 0.0, 0.0])
    assert pd.found_by(MODELS["box"], box, sp.PLANE, over, 0.04, LIMITS, span) is None


def test_a_miss_weighs_by_its_likelihood_under_each_hypothesis():
    """``weigh``: a miss multiplies a hypothesis by ``1 - (1 - miss) q``, q its chance of
    the feature there (1 for a face sure under the beams, 0 for none)."""
    box, tall = exact("box", POSE), exact("tall_box", POSE)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    goal = ch.candidate(box, top, 0.0, "")
    box_p = replace(box, probability=0.5)
    far = replace(exact("box", sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0])), probability=0.5)
    evidence = ev.Evidence()
    evidence.missed(goal)
    p = ev.weigh([box_p, far], ev.outcome_likelihoods(MODELS, [box_p, far], evidence,
                                                      LIMITS, 0.05))
    assert p == pytest.approx([0.05 / 1.05, 1.0 / 1.05])
    assert tall is not None


def test_a_find_weighs_by_its_chance_under_each_hypothesis():
    """A goal that sensed its feature as planned multiplies a hypothesis by
    ``max((1 - miss) q, FOUND_ANYWAY)``, q the chance of its spot on the face: the box
    whose top is under the beams by 0.95, the box half a metre away (no face there) by
    FOUND_ANYWAY, and a box whose top ends 1 cm past the spot by 0.95 too, though the
    beams' circle (which a miss is weighed by) is partly past it; a goal whose feature
    went to another object (``goal_ended`` without a feature) is no find."""
    box = replace(exact("box", POSE), probability=0.5)
    far = replace(exact("box", sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0])), probability=0.5)
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    goal = ch.candidate(box, top, 0.0, "")
    feature = SensedFeature(sp.PLANE, POSE, np.eye(6) * 1e-6)
    evidence = ev.Evidence()
    assert evidence.goal_ended(goal, None, (), feature) == ev.SENSED
    assert evidence.found == [goal]
    likelihoods = ev.outcome_likelihoods(MODELS, [box, far], evidence, LIMITS, 0.05)
    assert likelihoods == pytest.approx([0.95, ev.FOUND_ANYWAY])
    spot_in_box = sp.oplus(sp.ominus(POSE), goal.x)[:2]          # the spot, box frame
    shift = 0.06 - 0.01 - spot_in_box[1]                  # its +y side 1 cm past the spot
    edge = replace(exact("box", sp.oplus(POSE, [0, -shift, 0, 0, 0, 0])), probability=0.5)
    assert goal.span / 2 > 0.01
    assert ev.chances(MODELS, [edge], [goal], LIMITS)[0, 0] == pytest.approx(0.0)
    assert ev.outcome_likelihoods(MODELS, [edge], evidence, LIMITS, 0.05) == \
        pytest.approx([0.95])
    p = ev.weigh([box, far], likelihoods)
    assert p == pytest.approx([0.95 / (0.95 + ev.FOUND_ANYWAY),
                               ev.FOUND_ANYWAY / (0.95 + ev.FOUND_ANYWAY)])
    given_away = ev.Evidence()
    given_away.goal_ended(goal, None, (feature,), None)
    assert given_away.found == [] and given_away.features == [feature]


def test_a_ring_on_two_heights_is_a_step_and_one_partly_off_the_object_is_partial():
    """The straddle's reasons: over a block's top near its edge, the fingers' circle
    partly past it (partial, not a step: past it is lower); over the block's top beside
    the tall box's (the same pose), the ring meets the higher top (a step); the beams on
    one face and nothing else: not mixed."""
    block = exact("block", POSE)
    top = next(t for t in SENSABLE.targets["block"] if t.feature == "face_1")
    place = sp.oplus(POSE, top.frame)
    wide = replace(top, span=0.072)
    near_edge = sp.oplus(place, [0.0, 0.03, 0.0, 0.0, 0.0, 0.0])[None]
    partial, step, mixed, beams_on = sd.straddle_reasons(MODELS["block"], block, [wide],
                                                         near_edge, LIMITS)
    assert partial[0] and not step[0] and not mixed[0] and not beams_on[0]
    # Lower by more than the reach, beside the block: the fingers' circle over its top,
    # nothing at the spot itself: a step all the same.
    beside = sp.oplus(place, [0.0, 0.055, -0.06, 0.0, 0.0, 0.0])[None]
    partial, step, mixed, _ = sd.straddle_reasons(MODELS["block"], block, [wide], beside,
                                                  LIMITS)
    assert step[0] and not partial[0] and not mixed[0]
    far_off = sp.oplus(place, [0.0, 0.2, -0.06, 0.0, 0.0, 0.0])[None]
    assert not any(r[0] for r in sd.straddle_reasons(MODELS["block"], block, [wide],
                                                     far_off, LIMITS))   # a clean miss
    # Well inside the block's top, nothing to say: the beams on it. Nearer its edge, the
    # fingers' circle partly past it but the beams on: a partial straddle, beams on.
    centre = place[None]
    *reasons, beams_on = sd.straddle_reasons(MODELS["block"], block,
                                             [replace(top, span=0.02)], centre, LIMITS)
    assert not any(r[0] for r in reasons) and beams_on[0]
    inner = sp.oplus(place, [0.0, 0.03 - 0.013, 0.0, 0.0, 0.0, 0.0])[None]
    partial, step, mixed, beams_on = sd.straddle_reasons(
        MODELS["block"], block, [replace(top, span=0.02)], inner, LIMITS)
    assert partial[0] and beams_on[0] and not step[0] and not mixed[0]


def test_the_beams_on_two_faces_bar_a_goal_on_its_own_hypothesis_not_on_another():
    """``unsafe``: a step bars a goal on any hypothesis; the beams on two faces bar it on
    its own (the plane it would sense there is biased) but not on another whose surfaces
    are under every beam (each beam guards the approach), unless a beam is past it; a
    partial straddle bars it on its own, and on another only with a beam past the object
    or on two faces."""
    t, f = True, False
    reasons = {"step": (f, t, f, t), "mixed": (f, f, t, t), "mixed, a beam past": (f, f, t, f),
               "partial, beams on": (t, f, f, t), "partial, a beam past": (t, f, f, f),
               "partial and mixed": (t, f, t, t), "none": (f, f, f, t)}
    own = {name: bool(sd.unsafe(tuple(np.array([r]) for r in rs), True)[0])
           for name, rs in reasons.items()}
    other = {name: bool(sd.unsafe(tuple(np.array([r]) for r in rs), False)[0])
             for name, rs in reasons.items()}
    assert own == {"step": t, "mixed": t, "mixed, a beam past": t, "partial, beams on": t,
                   "partial, a beam past": t, "partial and mixed": t, "none": f}
    assert other == {"step": t, "mixed": f, "mixed, a beam past": t, "partial, beams on": f,
                     "partial, a beam past": t, "partial and mixed": t, "none": f}
    assert not sd.unsafe(tuple(np.array([r]) for r in reasons["mixed"]), True,
                         two_faces=False)[0]


def test_a_chamfer_goal_over_a_boxs_edge_is_a_candidate_that_tells_the_two_apart():
    """Box against chamfered box at one place: the chamfer's plane, approached along its
    normal, has the beams on the box's top and side there (two faces of the box, all
    surfaces): no hazard on the box, so the chamfer is a candidate, the one goal that
    tells them apart (before, it was barred, and the demo's seed 2 ended at 0.50 each)."""
    box, chamfered = exact("box", POSE), exact("chamfered_box", POSE)
    chamfer = [t for t in SENSABLE.targets["chamfered_box"] if t.feature == "face_4"]
    assert chamfer
    place = sp.oplus(POSE, chamfer[0].frame)[None]
    narrow = [replace(chamfer[0], span=LIMITS.narrowest_span)]
    _, step, mixed, beams_on = sd.straddle_reasons(MODELS["box"], box, narrow, place, LIMITS)
    assert mixed[0] and beams_on[0] and not step[0]
    hypotheses = (box, chamfered)
    found = ch.candidates(SENSABLE, hypotheses, np.array([0.5, 0.5]), ev.Evidence(), 2)
    assert ("chamfered_box", "face_4") in {(hypotheses[k].model, t.feature)
                                           for k, t in found}


def test_a_probe_lies_on_one_hypothesis_where_its_rival_has_nothing():
    """``probe_targets``: between an L block and its mirror at one place, a spot on the
    L's top over the mirror's notch, the fingers closed, with room on the L for the
    fingers' circle and nothing of the mirror under it; none where the rival covers the
    whole face (the L against a block of the same place and a larger top: the tall box
    over it); one kept off a place to avoid."""
    pose = np.array([0.60, -0.05, 0.20, 0.0, 0.0, 0.3])
    l_block, mirror = exact("l_block", pose), exact("l_block_mirror", pose)
    probes = pr.probe_targets(SENSABLE, l_block, mirror, (l_block, mirror))
    assert len(probes) == 1
    probe = probes[0]
    assert probe.feature == "face_1" and probe.spot >= pr.PROBE_SPOT
    assert probe.span == pytest.approx(LIMITS.narrowest_span)
    place = sp.oplus(pose, probe.frame)
    need = LIMITS.narrowest_span / 2 + LIMITS.margin
    face = MODELS["l_block"].model.face("face_1")
    assert face.room(probe.frame[:3]) >= need - 1e-9
    # The mirror's notch is at -x, +y of the L's frame: x < 0.05, y > 0.04.
    assert probe.frame[0] < 0.05 - need + 1e-9 and probe.frame[1] > 0.04 + need - 1e-9
    assert pd.found_by(MODELS["l_block_mirror"], mirror, sp.PLANE, place, 0.04, LIMITS,
                       probe.span) is None
    assert pd.found_by(MODELS["l_block"], l_block, sp.PLANE, place, 0.04, LIMITS,
                       probe.span) is not None
    covering = exact("tall_box", sp.oplus(pose, [0.05, 0.04, 0, 0, 0, 0]))
    assert pr.probe_targets(SENSABLE, l_block, covering) == []
    again = pr.probe_targets(SENSABLE, l_block, mirror, (l_block, mirror),
                             avoid=place[None, :3], radius=0.02)
    assert all(np.linalg.norm(sp.oplus(pose, t.frame)[:3] - place[:3]) >= 0.02
               for t in again)
