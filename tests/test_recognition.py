"""Recognition by constraints, without ROS: synthetic features of every model of the
library at random poses, drawn from their covariances (april_recognition.synthetic)."""

import json
import zlib
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

import april_spmodel as sp
from april_description.config_file import ConfigError, share_file
from april_description.footprints import footprint_area_std
from april_description.models import load_models
from april_recognition import cli
from april_recognition import pruning as pr
from april_recognition import synthetic as syn
from april_recognition.answers import keep, within
from april_recognition.files import load_query, query_text
from april_recognition.guesses import (
    align,
    any_normal,
    kabsch,
    rotations,
    spanning,
    turned_to_yaw,
    yaw_of,
)
from april_recognition.location import (
    Locator,
    _wrap_half_turn,
    clutter_density,
)
from april_recognition.models import ModelFeature, _angles, compile_library, geometric_classes
from april_recognition.pruning import (
    EXACT,
    binary,
    chi2_gate,
    kind_key,
    length_std,
    one_dof,
    pair_values,
    prior_unary,
    query_quantile,
    sensed_pairs,
    size_evidence,
    tables,
    unary,
)
from april_recognition.recognizer import OUTLIER_SCALE, Hypothesis, Recognizer
from april_recognition.sensed import (
    KIND_BY_NAME,
    Footprint,
    InputError,
    SensedFeature,
    Support,
    footprint,
    sensed_feature,
)

LIBRARY = load_models()
MODELS = compile_library(LIBRARY)
RECOGNIZER = Recognizer(MODELS)
TABLE = Support(0.20)
FOOTPRINT_COV = np.diag([0.005**2, 0.005**2, np.radians(2.0) ** 2])


@pytest.fixture
def rng(request):
    """A generator seeded from the test's name: each test's draws are its own and fixed."""
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def faces_but_base(model):
    return [f.name for f in model.model.faces if f is not model.model.base_face]


def footprint_of(model, pose, rng) -> Footprint:
    """The fixed vision's footprint of a model at ``pose``, with its noise."""
    return syn.measured_footprint(model, pose, rng, FOOTPRINT_COV)


def location_nees(model, hyp, pose, upright=True) -> float:
    """NEES of a hypothesis's location against the true pose, the smallest over the
    model's symmetries (any equivalent frame is the right answer)."""
    best = np.inf
    for s, up in zip(model.model.symmetries, model.upright, strict=True):
        if upright and not up:
            continue
        truth = sp.matrix_to_location(sp.location_to_matrix(pose) @ s)
        e = sp.oplus(sp.ominus(hyp.x), truth)
        best = min(best, float(e @ np.linalg.solve(hyp.cov, e)))
    return best


# --- the model library's features -------------------------------------------------------

def test_features_are_derived_from_the_model_file():
    box = MODELS["box"]
    kinds = [f.kind for f in box.features]
    assert (kinds.count(sp.PLANE), kinds.count(sp.EDGE), kinds.count(sp.VERTEX)) == (6, 12, 8)
    top = box.features[box.index["face_1"]]
    np.testing.assert_allclose(sp.angles_to_rotation(top.x[3:])[:, 2], [0, 0, 1], atol=1e-12)
    assert top.diameter == pytest.approx(np.hypot(0.16, 0.12))
    edge = box.features[box.index["edge_4_5"]]           # the -y top edge, x along +x
    np.testing.assert_allclose(edge.x[:3], [-0.08, -0.06, 0.06])
    np.testing.assert_allclose(sp.angles_to_rotation(edge.x[3:])[:, 0], [1, 0, 0], atol=1e-12)
    assert edge.length == pytest.approx(0.16)
    # The pair tables: the top and the base are opposite faces 6 cm apart.
    angle, _ = box.pairs[sp.PLANE, sp.PLANE]["angle"]
    gap, parallel = box.pairs[sp.PLANE, sp.PLANE]["distance"]
    assert angle[0, 1] == pytest.approx(np.pi) and parallel[0, 1] and gap[0, 1] == 0.06


@pytest.mark.parametrize(("name", "count", "upright"), [
    ("box", 4, 2), ("block", 4, 2), ("tall_box", 4, 2), ("t_block", 2, 1), ("wedge", 1, 1),
    ("l_block", 1, 1), ("l_block_mirror", 1, 1), ("ramp", 1, 1), ("chamfered_box", 1, 1),
])
def test_each_models_symmetries_are_found(name, count, upright):
    model = MODELS[name]
    assert len(model.model.symmetries) == count
    assert int(model.upright.sum()) == upright
    for s in model.model.symmetries:                 # each maps the solid onto itself
        mapped = model.model.vertices @ s[:3, :3].T + s[:3, 3]
        d = np.linalg.norm(mapped[:, None] - model.model.vertices[None], axis=2)
        assert np.max(np.min(d, axis=1)) < 1e-9 and np.linalg.det(s[:3, :3]) > 0


def test_the_library_has_the_pairs_the_vision_cannot_tell_apart():
    same = {n: LIBRARY[n] for n in ("box", "tall_box", "ramp", "chamfered_box")}
    footprints = {n: tuple(np.round(m.vertices[list(m.base_face.vertices)], 9).ravel())
                  for n, m in same.items()}
    assert len(set(footprints.values())) == 1          # one footprint, four models
    assert LIBRARY["tall_box"].height > LIBRARY["box"].height
    assert any(not e.convex for e in LIBRARY["t_block"].edges)
    assert len(LIBRARY.names()) >= 8


# --- recognition ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", LIBRARY.names())
def test_with_every_face_but_the_base_the_true_model_wins_at_its_pose(name, rng):
    model = MODELS[name]
    for _ in range(2):
        pose = syn.random_resting_pose(rng)
        sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
        result = RECOGNIZER.recognize(sensed, footprint_of(model, pose, rng), TABLE)
        best = result.best
        assert best.model == name, [(h.model, h.probability) for h in result.hypotheses[:3]]
        # Each face paired with itself (or its image under a symmetry that keeps the model
        # on its base). A true pairing fails a 99 % gate one time in a hundred, and then
        # goes to the null branch.
        faces = faces_but_base(model)
        images = {tuple(model.features[p].name for p in perm[[model.index[f] for f in faces]])
                  for perm, up in zip(model.permutations, model.upright, strict=True) if up}
        assert any(all(b in (None, s) for b, s in zip(best.pairings, image, strict=True))
                   for image in images), (best.pairings, images)
        assert sum(p is None for p in best.pairings) <= RECOGNIZER.max_nulls
        # Within the 99.9 % chi-square bound of 6 dof, against the truth or a symmetric copy.
        assert location_nees(model, best, pose) < chi2.ppf(0.999, 6)


@pytest.mark.parametrize("name", ["box", "wedge", "l_block", "t_block"])
def test_with_one_or_two_features_the_true_model_survives(name, rng):
    """The top, then the top and a side: the true model is among the hypotheses each
    time, and each feature added leaves no more models than before among those that
    trust the footprint (a feature only prunes), down to those every face but the base
    leaves. (The footprint's null branch keeps more, its footprint ten times wider.)"""
    model = MODELS[name]
    pose = syn.random_resting_pose(rng)
    fp = footprint_of(model, pose, rng)
    top = next(f.name for f in model.model.faces if f.normal[2] > 0.5)
    side = next(f.name for f in model.model.faces if abs(f.normal[2]) < 1e-9)
    survivors = []
    for chosen in ([top], [top, side], faces_but_base(model)):
        sensed = [syn.observe(model, f, pose, rng) for f in chosen]
        result = RECOGNIZER.recognize(sensed, fp, TABLE)
        survivors.append({h.model for h in result.hypotheses if not h.footprint_left_out})
        assert name in survivors[-1]
    assert len(survivors[0]) >= len(survivors[1]) >= len(survivors[2])
    assert len(survivors[0]) > len(survivors[2]) or survivors[0] == {name}


def test_one_answer_is_reported_once(rng):
    """A sensed edge on the line of two collinear model edges (the T block's crossbar,
    either side of the stem) may be either: the two interpretations put the model at one
    location, and that location is one hypothesis."""
    model = MODELS["t_block"]
    edges = model.by_kind[sp.EDGE]
    pair = model.pairs[sp.EDGE, sp.EDGE]
    i, k = next((i, k) for i, k in np.argwhere((pair["angle"][0] < 1e-6)
                                               & (pair["distance"][0] < 1e-6)) if i < k)
    twins = {model.features[edges[i]].name, model.features[edges[k]].name}
    pose = syn.random_resting_pose(rng)
    sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
    sensed.append(syn.observe(model, sorted(twins)[0], pose, rng))
    result = RECOGNIZER.recognize(sensed, footprint_of(model, pose, rng), TABLE)
    assert result.best.model == "t_block" and result.best.pairings[-1] in twins
    mine = [h for h in result.hypotheses if h.model == "t_block"]
    for a in range(len(mine)):
        for b in range(a):
            e = sp.oplus(sp.ominus(mine[a].x), mine[b].x)
            assert float(e @ np.linalg.solve(mine[a].cov, e)) > 1.0


@pytest.mark.parametrize("target", [0.0, np.pi])
def test_a_true_parallel_pair_fails_its_angle_gate_at_the_gate_rate(rng, target):
    """Planes of a model at an angle of 0 (or pi): the sensed angle is the norm of a 2-D
    error there, and its test (2 dof, as its 1-dof equivalent) rejects a true pair at the
    rate 1 - gate, within three binomial standard deviations of the sample size."""
    model = MODELS["l_block"]
    angle = model.pairs[sp.PLANE, sp.PLANE]["angle"][0]
    planes = model.by_kind[sp.PLANE]
    i, k = next((i, k) for i, k in np.argwhere(np.abs(angle - target) < 1e-6) if i != k)
    names = [model.features[planes[i]].name, model.features[planes[k]].name]
    samples, gate = 1000, chi2.ppf(0.99, 1)
    fails = 0
    for _ in range(samples):
        pose = syn.random_resting_pose(rng)
        a, b = (syn.observe(model, n, pose, rng) for n in names)
        fails += pair_values((sp.PLANE, sp.PLANE), a, b)["angle"][2][target] > gate
    bound = 3 * np.sqrt(0.01 * 0.99 / samples)
    assert abs(fails / samples - 0.01) < bound      # 1 dof would reject 3.6 %: 8 sigma off


def test_a_spurious_plane_goes_to_the_null_branch_and_the_winner_stays(rng):
    """With a plane of no model among the faces, the winner is the same model, the plane
    goes to the null branch and every other pairing and the location stay as they were."""
    for name in ("t_block", "chamfered_box", "l_block"):
        model = MODELS[name]
        pose = syn.random_resting_pose(rng)
        sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
        fp = footprint_of(model, pose, rng)
        clean = RECOGNIZER.recognize(sensed, fp, TABLE).best
        # A true interpretation passes all its gates with probability 0.99 or more (the
        # Bonferroni quantile): these draws, fixed by the seed, do.
        assert clean.model == name and None not in clean.pairings
        spurious = syn.spurious_plane(rng, pose[:3])
        with_it = RECOGNIZER.recognize([sensed[0], spurious, *sensed[1:]], fp, TABLE).best
        assert with_it.model == name
        assert with_it.pairings == (clean.pairings[0], None, *clean.pairings[1:])
        # The null branch adds no measurement: the same location, to a small fraction of
        # its uncertainty.
        e = sp.oplus(sp.ominus(clean.x), with_it.x)
        assert float(e @ np.linalg.solve(clean.cov, e)) < 1e-3


def test_mirror_images_are_told_apart_once_a_feature_breaks_the_symmetry(rng):
    """An L block and its mirror image share every face's shape; resting on the table, the
    mirror is not the L turned over, so the faces of the notch tell them apart."""
    for name, other in (("l_block", "l_block_mirror"), ("l_block_mirror", "l_block")):
        model = MODELS[name]
        pose = syn.random_resting_pose(rng)
        side = next(f.name for f in model.model.faces if f.normal[1] < -0.5)   # 10 x 5 cm
        alone = RECOGNIZER.recognize([syn.observe(model, side, pose, rng)],
                                     footprint_of(model, pose, rng), TABLE)
        assert {name, other} <= {h.model for h in alone.hypotheses}   # that side: both
        sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
        told = RECOGNIZER.recognize(sensed, footprint_of(model, pose, rng), TABLE)
        assert told.best.model == name and other not in {h.model for h in told.hypotheses}


def test_without_the_support_a_turned_over_model_is_as_good(rng):
    """Not knowing that the object rests on its base, the L and its mirror turned over are
    the same solid: both fit every face but the base."""
    model = MODELS["l_block"]
    pose = syn.random_resting_pose(rng)
    sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
    models = {h.model for h in RECOGNIZER.recognize(sensed).hypotheses}
    assert {"l_block", "l_block_mirror"} <= models


def test_the_prior_alone_gives_every_model_at_the_footprint(rng):
    model = MODELS["ramp"]
    pose = syn.random_resting_pose(rng)
    result = RECOGNIZER.recognize([], footprint_of(model, pose, rng), TABLE)
    counts = {n: sum(h.model == n for h in result.hypotheses) for n in LIBRARY.names()}
    # One pose for a model with a half-turn symmetry about z, two (yaw, yaw + pi) else.
    assert counts["box"] == 1 and counts["ramp"] == 2 and counts["l_block"] == 2
    # The prior alone: every model equally likely, a two-pose model's split between them.
    per_model = {n: sum(h.probability for h in result.hypotheses if h.model == n)
                 for n in LIBRARY.names()}
    np.testing.assert_allclose(list(per_model.values()), 1.0 / len(per_model), rtol=1e-4)
    for h in result.hypotheses:
        assert h.probability == pytest.approx(per_model[h.model] / counts[h.model], rel=1e-4)
    assert result.nodes_expanded == 0 or result.nodes_expanded >= len(LIBRARY.names())


def test_probabilities_sum_to_one_and_rank_the_hypotheses(rng):
    model = MODELS["box"]
    kept = 0
    for _ in range(5):
        pose = syn.random_resting_pose(rng)
        sensed = [syn.observe(model, "face_1", pose, rng)]
        result = RECOGNIZER.recognize(sensed, footprint_of(model, pose, rng), TABLE)
        scores = [h.score for h in result.hypotheses]
        assert scores == sorted(scores, reverse=True)
        if result.hypotheses:
            assert sum(h.probability for h in result.hypotheses) == pytest.approx(1.0)
        kept += "box" in {h.model for h in result.hypotheses}
    # The top's 1 mm of height error passes the 99 % gate but for a rare draw.
    assert kept >= 4


def test_the_location_jacobian_is_the_derivative_of_the_residuals(rng):
    model = MODELS["chamfered_box"]
    pose = syn.random_resting_pose(rng)
    names = [f.name for f in model.features if f.name != model.model.base_face.name][:16]
    sensed = [syn.observe(model, n, pose, rng) for n in names]
    locator = Locator(model, sensed, footprint_of(model, pose, rng), TABLE)
    prob = locator.problem([(k, model.index[n]) for k, n in enumerate(names)])
    r = sp.angles_to_rotation(pose[3:] + [0.01, -0.02, 0.05])
    t = pose[:3] + [0.003, -0.002, 0.004]
    analytic, numeric = locator.jacobian(prob, r, t), locator.numeric_jacobian(prob, r, t)
    assert np.all(np.isfinite(analytic))
    np.testing.assert_array_less(np.abs(analytic - numeric), 1e-6)
    # Linearized together, the residuals are residuals' own, kind by kind and in all.
    res, jac = locator.linearized(prob, r, t)
    np.testing.assert_allclose(res, locator.residuals(prob, r, t), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(jac, analytic)


# --- bad input ---------------------------------------------------------------------------

GOOD_X, GOOD_COV = np.array([0.6, 0.0, 0.26, 0.0, 0.0, 0.3]), np.diag([1e-6] * 6)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"x": [0.6, float("nan"), 0.26, 0, 0, 0]}, "feature 3: location has a NaN"),
    ({"cov": -np.eye(6)}, "feature 3: covariance is not positive semi-definite"),
    ({"kind": "cylinder"}, "feature 3: unknown kind 'cylinder'"),
    ({"kind": 7}, "feature 3: unknown kind 7"),
    ({"cov": np.zeros((6, 6))}, "feature 3: covariance is singular in the components"),
    ({"kind": "plane", "length": 0.1}, "feature 3: a plane has no length"),
    ({"kind": "edge", "length": -0.1}, "feature 3: length must be a finite number >= 0"),
    ({"support_points": [[0, 0]]}, "support_points must be points of 3 coordinates"),
])
def test_a_bad_feature_is_refused_naming_it(kwargs, message):
    args = {"kind": "plane", "x": GOOD_X, "cov": GOOD_COV, **kwargs}
    with pytest.raises(InputError) as error:
        sensed_feature(args.pop("kind"), args.pop("x"), args.pop("cov"), name="feature 3",
                       **args)
    assert message in str(error.value)


def test_an_unknown_model_and_a_bad_gate_are_refused():
    with pytest.raises(ValueError, match="unknown model 'cube'"):
        LIBRARY["cube"]
    with pytest.raises(ValueError, match="gate must be in"):
        Recognizer(MODELS, gate=1.5)


# --- the query file and the command ------------------------------------------------------

def write_query(tmp_path, rng, name="ramp"):
    model = MODELS[name]
    pose = syn.random_resting_pose(rng)
    sensed = [syn.observe(model, f, pose, rng) for f in faces_but_base(model)]
    path = tmp_path / "query.yaml"
    path.write_text(query_text(sensed, footprint_of(model, pose, rng)))
    return path, pose


def test_the_query_file_round_trips(tmp_path, rng):
    path, _pose = write_query(tmp_path, rng)
    features, prior = load_query(path)
    assert len(features) == 5 and prior is not None
    assert features[0].kind == sp.PLANE and features[0].support_points.shape == (4, 3)


def test_recognize_prints_json_with_the_hypotheses(tmp_path, rng, capsys):
    path, pose = write_query(tmp_path, rng)
    assert cli.main([str(path), "--json", "--support-height", "0.2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"hypotheses", "nodes_expanded", "seconds"}
    best = out["hypotheses"][0]
    assert set(best) == {"model", "location", "covariance", "pairings", "score",
                         "probability", "footprint_left_out"}
    assert best["model"] == "ramp" and len(best["covariance"]) == 36
    assert [i for i, _ in best["pairings"]] == list(range(5))
    np.testing.assert_allclose(best["location"][:3], pose[:3], atol=0.01)
    assert best["footprint_left_out"] is False
    # The prior always trusted: no null branch, whose share (log 0.99 and its twin's
    # evidence, together under a tenth of a nat) the default's score holds.
    assert cli.main([str(path), "--json", "--support-height", "0.2",
                     "--footprint-outlier", "0"]) == 0
    trusting = json.loads(capsys.readouterr().out)["hypotheses"]
    assert trusting and not any(h["footprint_left_out"] for h in trusting)
    assert 0.0 < abs(trusting[0]["score"] - best["score"]) < 0.1


@pytest.mark.parametrize("name", LIBRARY.names())
def test_a_held_out_case_of_each_model_is_recognized_by_the_command(name, tmp_path, rng,
                                                                     capsys):
    """Every face but the base and three edges of a model on the table, sensed with noise
    (a spurious plane among them for every other model), no footprint, the table's height
    given (april_recognition.synthetic.held_out_case), through the recognize command: the
    right model on top, located within 3 sigma (its NEES against the truth or a copy
    under a symmetry that keeps the model on its base, under the 99.7 % quantile of
    chi-square with 6 dof). Its time is a benchmark's figure (recognition_benchmark.py
    held-out), not asserted here."""
    model = MODELS[name]
    spurious = LIBRARY.names().index(name) % 2 == 1
    sensed, pose = syn.held_out_case(model, rng, TABLE, spurious=spurious)
    faces = [f for f in sensed if f.kind == sp.PLANE]
    assert len(faces) == len(faces_but_base(model)) + spurious
    assert sum(f.kind == sp.EDGE for f in sensed) == 3
    path = tmp_path / "query.yaml"
    path.write_text(query_text(sensed))
    assert cli.main([str(path), "--json", "--support-height", "0.2"]) == 0
    out = json.loads(capsys.readouterr().out)
    best = out["hypotheses"][0]
    assert best["model"] == name, [(h["model"], h["probability"]) for h in out["hypotheses"]]
    located = Hypothesis(name, np.array(best["location"]),
                         np.reshape(best["covariance"], (6, 6)), (), best["score"])
    assert location_nees(model, located, pose) < chi2.ppf(0.997, 6)
    assert out["nodes_expanded"] > 0


def test_recognize_prints_a_table_a_person_reads(tmp_path, rng, capsys):
    path, _ = write_query(tmp_path, rng)
    assert cli.main([str(path), "--support-height", "0.2"]) == 0
    out = capsys.readouterr().out
    assert " 1. ramp: probability" in out and "features 0: face_" in out


def test_the_installed_example_is_the_l_block_where_its_comment_says(capsys):
    """share/april_recognition/examples/l_block.yaml, the file the docs point to: three
    faces of the L block at x 0.62, y -0.05, yaw 0.35 rad."""
    example = share_file("april_recognition", cli.__file__, "examples", "l_block.yaml")
    assert cli.main([str(example), "--json", "--support-height", "0.20"]) == 0
    best = json.loads(capsys.readouterr().out)["hypotheses"][0]
    assert best["model"] == "l_block"
    np.testing.assert_allclose(best["location"][:2], [0.62, -0.05], atol=0.01)
    assert best["location"][5] == pytest.approx(0.35, abs=0.02)


@pytest.mark.parametrize(("text", "message"), [
    ("features: [{kind: plane, location: [0, 0, 0, 0, 0, 0], covariance: [1]}]",
     "features[0].covariance: expected a list of 36 numbers"),
    ("features: [{kind: cone, location: [0, 0, 0, 0, 0, 0], covariance: []}]",
     "features[0].kind: unknown value 'cone'"),
    ("features: [{kind: plane, location: [0, 0, 0, 0, 0, .nan], covariance: "
     f"{[0.0] * 36}}}]", "features[0].location[5]: expected a finite number"),
    (f"features: [{{kind: plane, location: [0, 0, 0, 0, 0, 0], covariance: {[-1.0] * 36}}}]",
     "features[0]: covariance is not positive semi-definite"),
    ("prior: {x: 0, y: 0, yaw: 0}", "prior.covariance: missing"),
    ("features: [{kind: plane, location: [0, 0, 0, 0, 0, 0], covariance: "
     f"{np.eye(6).ravel().tolist()}, lokation: []}}]", "features[0]: unknown field(s): lokation"),
    ("features: [", "not valid YAML"),
])
def test_recognize_refuses_a_bad_file_in_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert cli.main([str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("recognize: error: ") and message in err and "\n" not in err


def test_a_malformed_model_file_is_refused_naming_it(tmp_path, rng, capsys):
    path, _ = write_query(tmp_path, rng)
    models = tmp_path / "models.yaml"
    models.write_text("models: {cube: {vertices: [[0, 0, 0]], faces: []}}")
    assert cli.main([str(path), "--models", str(models)]) == 1
    assert "models.yaml: models.cube.vertices: a solid needs at least 4 vertices" in \
        capsys.readouterr().err


def test_a_query_file_that_is_no_file_is_refused():
    with pytest.raises(ConfigError, match="cannot read"):
        load_query("/nonexistent/query.yaml")


# --- the recognizer's parts, on exact features of the box ----------------------------------

#: The box (16 x 12 x 6 cm, its frame at the centre of its base) on the table, where the
#: exact features below put it.
BOX_POSE = np.array([0.6, 0.05, 0.20, 0.0, 0.0, 0.4])
BOX_FOOTPRINT = Footprint(0.6, 0.05, 0.4, FOOTPRINT_COV)
Q1 = float(chi2.ppf(0.99, 1))


def exact_feature(name, std=None, move=None, model="box", pose=BOX_POSE) -> SensedFeature:
    """Model feature ``name`` at ``pose``, without noise, with the covariance diag(std^2)
    (the kind's synthetic one by default); ``move`` (6,), in the feature's own frame."""
    model = MODELS[model]
    f = model.features[model.index[name]]
    std = syn.STD[f.kind] if std is None else np.asarray(std, dtype=float)
    x = sp.oplus(pose, f.x)
    if move is not None:
        x = sp.oplus(x, move)
    return SensedFeature(f.kind, x, np.diag(std**2))


def turned(f, axis, angle) -> SensedFeature:
    """``f`` turned by ``angle`` about the world ``axis`` through its origin."""
    r = sp.rotation_vector_to_matrix(angle * np.asarray(axis, dtype=float))
    x = np.r_[f.x[:3], sp.rotation_to_angles(r @ sp.angles_to_rotation(f.x[3:]))]
    return SensedFeature(f.kind, x, f.cov, f.length, f.support_points)


def shifted(f, d) -> SensedFeature:
    """``f`` moved by ``d`` (3,), world."""
    return SensedFeature(f.kind, np.r_[f.x[:3] + d, f.x[3:]], f.cov, f.length,
                         f.support_points)


def names_of(model, mask, kind) -> set:
    return {model.features[i].name for i in model.by_kind[kind] if mask[i]}


def box_edges(horizontal: bool, z=None, along=None) -> set:
    """The box's edges, horizontal or vertical, at model height ``z``, along model x or y."""
    box = MODELS["box"]
    out = set()
    for i in box.by_kind[sp.EDGE]:
        f = box.features[i]
        u = sp.angles_to_rotation(f.x[3:])[:, 0]
        if (abs(u[2]) < 1e-9) != horizontal:
            continue
        if z is not None and abs(f.x[2] - z) > 1e-9:
            continue
        if along is not None and abs(abs(u[along]) - 1.0) > 1e-9:
            continue
        out.add(f.name)
    return out


def test_the_recognizers_settings_are_checked_and_its_gates_tabled():
    for gate in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError) as error:
            Recognizer(MODELS, gate=gate)
        assert str(error.value) == f"gate must be in (0, 1), got {gate}"
    with pytest.raises(ValueError) as error:
        Recognizer(MODELS, max_nulls=-1)
    assert str(error.value) == "max_nulls must be >= 0, got -1"
    assert (RECOGNIZER.gate, RECOGNIZER.max_nulls, RECOGNIZER.workspace,
            RECOGNIZER.max_hypotheses) == (0.99, 2, 1.0, 20)
    r = Recognizer(MODELS, gate=0.95, max_nulls=0, workspace=2.0, max_hypotheses=3)
    assert (r.gate, r.max_nulls, r.workspace, r.max_hypotheses) == (0.95, 0, 2.0, 3)
    assert r.models == MODELS and r.models is not MODELS
    for k in range(1, 7):                   # the size gate's quantiles, cached
        assert chi2_gate(0.95, k) == pytest.approx(chi2.ppf(0.95, k), rel=1e-12)
    # The gate of d dof at index d, for d up to 399; none (inf) for 0 dof.
    assert r.thresholds.shape == (400,) and r.thresholds[0] == np.inf
    np.testing.assert_allclose(r.thresholds[1:], chi2.ppf(0.95, np.arange(1, 400)), rtol=1e-12)


def test_the_test_quantile_is_bonferronis_over_a_querys_tests():
    """M = one test per constraint of each pair of sensed features + 4 unary tests per
    feature; each at the 1-dof quantile 1 - (1 - gate) / M, M at least 1."""
    assert query_quantile(RECOGNIZER.gate, [], {}) == pytest.approx(chi2.ppf(0.99, 1), rel=1e-12)
    one = [exact_feature("face_1")]
    assert query_quantile(RECOGNIZER.gate, one, {}) == pytest.approx(chi2.ppf(1 - 0.01 / 4, 1),
                                                              rel=1e-12)
    three = [exact_feature("vertex_4"), exact_feature("vertex_5"), exact_feature("face_1")]
    pairs = sensed_pairs(three)     # a distance and two signed distances: 3 + 4 * 3 = 15
    assert sum(len(v) for v in pairs.values()) == 3
    assert query_quantile(RECOGNIZER.gate, three, pairs) == pytest.approx(
        chi2.ppf(1 - 0.01 / 15, 1), rel=1e-12)


def test_the_pair_tables_are_keyed_later_kind_first():
    P, E, V = sp.PLANE, sp.EDGE, sp.VERTEX
    expected = {(P, P): ((P, P), False), (E, E): ((E, E), False), (V, V): ((V, V), False),
                (E, P): ((E, P), False), (P, E): ((E, P), True),
                (V, P): ((V, P), False), (P, V): ((V, P), True),
                (V, E): ((V, E), False), (E, V): ((V, E), True)}
    for (a, b), want in expected.items():
        assert kind_key(a, b) == want
        assert want[0] in MODELS["box"].pairs


def test_the_small_helpers_compute_what_they_say():
    # An edge's length std: sqrt(2 * the mean of its two across variances), at least 1e-6 m.
    edge = SensedFeature(sp.EDGE, GOOD_X, np.diag([0, 4e-6, 2e-6, 0, 0, 0]))
    assert length_std(edge) == pytest.approx(np.sqrt(6e-6), rel=1e-12)
    assert length_std(SensedFeature(sp.EDGE, GOOD_X, np.zeros((6, 6)))) == \
        pytest.approx(np.sqrt(2e-12), rel=1e-12)
    # The 2-dof gate is the 1-dof gate at the same confidence; 0 is 0.
    assert one_dof(chi2.ppf(0.99, 2)) == pytest.approx(chi2.ppf(0.99, 1), rel=1e-9)
    assert one_dof(0.0) == 0.0
    # Whether the second pairing makes every pairing the first makes, and more.
    assert within((0, None), (0, 1)) and within((None, None), (0, 1))
    assert not within((0, 1), (0, 1)) and not within((0, 1), (0, None))
    assert not within((1, None), (0, 1)) and not within((None, 2), (0, 1))


def test_the_sensed_values_of_each_pair_of_kinds(rng):
    """Exact values by hand: the plane z = 0 (normal +z), vertices, an edge along x."""
    cov = np.diag([1e-6] * 6)
    plane = SensedFeature(sp.PLANE, np.zeros(6), cov)
    high = SensedFeature(sp.PLANE, np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0]), cov)
    tilted = SensedFeature(sp.PLANE, np.array([0.0, 0.0, 0.05, np.radians(20), 0.0, 0.0]),
                           cov)
    wall = SensedFeature(sp.PLANE, np.array([0.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0]), cov)
    edge = SensedFeature(sp.EDGE, np.array([0.0, 0.1, 0.3, 0.0, 0.0, 0.0]), cov)
    edge2 = SensedFeature(sp.EDGE, np.array([0.0, 0.1, 0.35, 0.0, 0.0, np.radians(20)]), cov)
    v0 = SensedFeature(sp.VERTEX, np.zeros(6), cov)
    v1 = SensedFeature(sp.VERTEX, np.array([0.3, 0.4, -0.2, 0.0, 0.0, 0.0]), cov)
    P, E, V = sp.PLANE, sp.EDGE, sp.VERTEX

    def check(key, a, b, want: dict):
        got = pair_values(key, a, b)
        assert set(got) == set(want)
        for name, (value, at) in want.items():
            assert got[name][0] == pytest.approx(value, abs=1e-9), name
            assert got[name][1] > 0 and set(got[name][2]) == set(at), name

    check((P, P), plane, high, {"angle": (0.0, {0.0, np.pi}), "distance": (0.05, set())})
    # 20 degrees apart: still parallel for the sensed distance (to 30 degrees)
    assert set(pair_values((P, P), plane, tilted)) == {"angle", "distance"}
    assert pair_values((P, P), plane, tilted)["angle"][0] == pytest.approx(np.radians(20))
    check((P, P), plane, wall, {"angle": (np.pi / 2, {0.0, np.pi})})
    check((E, E), edge, edge2, {"angle": (np.radians(20), {0.0}), "distance": (0.05, set())})
    check((E, P), edge, plane, {"angle": (np.pi / 2, {0.0}), "signed distance": (0.3, set())})
    check((V, P), v1, plane, {"signed distance": (-0.2, set())})
    check((V, E), v0, edge, {"distance": (np.hypot(0.1, 0.3), {0.0})})
    check((V, V), v0, v1, {"distance": (np.sqrt(0.29), set())})
    # The 2-dof tests at 0 (and pi) are the misalignments' 1-dof equivalents.
    d2 = sp.misalignment_between_planes(plane.x, plane.cov, tilted.x, tilted.cov)
    assert pair_values((P, P), plane, tilted)["angle"][2][0.0] == pytest.approx(one_dof(d2))
    d2 = sp.misalignment_between_planes(plane.x, plane.cov, tilted.x, tilted.cov,
                                        antiparallel=True)
    assert pair_values((P, P), plane, tilted)["angle"][2][np.pi] == pytest.approx(one_dof(d2))
    # Every pair of a query, i < k, the later kind first.
    pairs = sensed_pairs([v1, plane, edge])
    assert sorted(pairs) == [(0, 1), (0, 2), (1, 2)]
    assert set(pairs[0, 2]) == {"distance"}
    assert pairs[0, 1]["signed distance"][0] == pytest.approx(-0.2)
    assert pairs[1, 2]["signed distance"][0] == pytest.approx(0.3)     # the edge's, swapped
    assert pairs[1, 2]["angle"][0] == pytest.approx(np.pi / 2)


def test_the_binary_table_is_each_pairs_worst_squared_distance():
    """binary's (n, m, n, m) table, entry by entry against the pairs' sensed values and the
    model's tables: the largest (v - v_m)^2 / var over the constraints that apply (the
    2-dof equivalent where the model's value is 0 or pi), inf for one that applies and
    could not be computed (the top and a side are not parallel: no distance between
    them), for kinds that do not match, and for a feature with itself."""
    box = MODELS["box"]
    names = ("face_1", "edge_4_5", "face_3", "vertex_2", "face_2", "edge_0_4")
    moves = ([0, 0, 0.002, 0.003, 0, 0], [0, 0.001, 0, 0, 0, 0], None,
             [0.001, -0.002, 0.001, 0, 0, 0], [0, 0, -0.001, 0, 0.004, 0], None)
    sensed = [exact_feature(n, move=m) for n, m in zip(names, moves, strict=True)]
    pairs = sensed_pairs(sensed)
    d2 = binary(box, sensed, pairs)
    m = len(box.features)
    assert d2.shape == (6, m, 6, m)
    kinds = np.array([f.kind for f in box.features])
    position = {k: {int(a): p for p, a in enumerate(box.by_kind[k])} for k in box.by_kind}

    def expected(i, a, k, b):
        if i == k or kinds[a] != sensed[i].kind or kinds[b] != sensed[k].kind:
            return np.inf
        key, swap = kind_key(sensed[i].kind, sensed[k].kind)
        (first, fa), (second, fb) = ((k, b), (i, a)) if swap else ((i, a), (k, b))
        measured = pairs[min(i, k), max(i, k)]
        worst = 0.0
        for name, (values, applies) in box.pairs[key].items():
            row, col = position[key[0]][fa], position[key[1]][fb]
            if not applies[row, col]:
                continue
            if name not in measured:
                return np.inf
            v, var, at = measured[name]
            model_value = values[row, col]
            value = (v - model_value) ** 2 / var
            for exact, there in at.items():
                if abs(model_value - exact) < EXACT:
                    value = np.inf if np.isnan(there) else there
            worst = max(worst, value)
        return worst

    for i in range(6):
        for k in range(6):
            for a in range(m):
                for b in range(m):
                    assert d2[i, a, k, b] == pytest.approx(expected(i, a, k, b), rel=1e-12), \
                        (i, box.features[a].name, k, box.features[b].name)
    np.testing.assert_array_equal(d2, d2.transpose(2, 3, 0, 1))
    assert "distance" not in pairs[0, 2] and np.isinf(d2[0, box.index["face_1"], 2,
                                                        box.index["face_0"]])
    top, side = box.index["face_1"], box.index["face_3"]
    assert d2[0, top, 2, side] < 1.0 < d2[0, top, 2, box.index["face_1"]]
    # The top edge lies in the top face: the misalignment from the face's normal, whose
    # linearization fails there, is no test; a vertical edge fails against the top.
    assert np.isnan(pairs[0, 1]["angle"][2][0.0])
    assert not np.isnan(d2).any()
    assert d2[0, top, 1, box.index["edge_0_4"]] == np.inf
    # The tree's tables: the unary tests, and the binary ones within the query's quantile.
    q1 = query_quantile(RECOGNIZER.gate, sensed, pairs)
    allowed, compatible = tables(box, sensed, pairs, q1, BOX_FOOTPRINT, TABLE)
    assert allowed.dtype == bool and compatible.dtype == bool
    for k, f in enumerate(sensed):
        np.testing.assert_array_equal(allowed[k], unary(box, f, q1)
                                      & prior_unary(box, f, BOX_FOOTPRINT, TABLE, q1))
    np.testing.assert_array_equal(compatible, d2 <= q1)
    assert allowed[0, top] and not allowed[0, side] and compatible[0, top, 2, side]


def test_coplanar_faces_and_collinear_edges_are_one_class():
    """The T block's two crossbar faces towards the stem are one plane, and its edges
    along them, at the top and at the base, are one line each; no other model of the
    library has such features. A plane with the other normal is not the same, an edge
    the other way along its line is."""
    t_block = MODELS["t_block"]
    merged = {t_block.features[a].name: t_block.features[c].name
              for a, c in enumerate(t_block.classes) if a != c}
    assert merged == {"face_8": "face_4", "edge_6_7": "edge_2_3", "edge_14_15": "edge_10_11"}
    for name, model in MODELS.items():
        if name != "t_block":
            np.testing.assert_array_equal(model.classes, np.arange(len(model.features)))

    flip = [0.0, np.pi, 0.0]                            # turned over: x and z reversed
    frames = ((sp.PLANE, [0, 0, 0, 0, 0, 0]), (sp.PLANE, [0.3, 0.2, 0, 0, 0, 1]),
              (sp.PLANE, [0, 0, 0, *flip]), (sp.PLANE, [0, 0, 0.01, 0, 0, 0]),
              (sp.EDGE, [0, 0, 0, 0, 0, 0]), (sp.EDGE, [0.5, 0, 0, *flip]),
              (sp.EDGE, [0, 0.01, 0, 0, 0, 0]), (sp.VERTEX, [0, 0, 0, 0, 0, 0]),
              (sp.VERTEX, [0, 0, 0, 0, 0, 0]))
    features = [ModelFeature("f", kind, np.array(x, dtype=float)) for kind, x in frames]
    np.testing.assert_array_equal(geometric_classes(features), [0, 0, 2, 3, 4, 4, 6, 7, 8])


def test_the_tree_over_classes_stands_for_their_features():
    """The class tables pass a class where one of its features passes; a complete
    interpretation of classes stands for those of their features that pass their own
    tables, in index order, the first pairing one of the orbits' features."""
    t_block = MODELS["t_block"]
    f4, f8, top = (t_block.index[n] for n in ("face_4", "face_8", "face_1"))
    sensed = [exact_feature(n, model="t_block") for n in ("face_4", "face_8", "face_1")]
    pairs = sensed_pairs(sensed)
    q1 = query_quantile(RECOGNIZER.gate, sensed, pairs)
    allowed, compatible = tables(t_block, sensed, pairs, q1, None, TABLE)
    reps, members, (by_class, pairs_by_class) = pr.class_tables(t_block.classes, allowed,
                                                                compatible)
    m = len(t_block.features)
    assert len(reps) == m - 3 and f8 not in reps and f4 in reps
    np.testing.assert_array_equal(members[f4], [f4, f8])
    c4 = int(np.flatnonzero(reps == f4)[0])
    assert by_class.shape == (3, m - 3) and pairs_by_class.shape == (3, m - 3, 3, m - 3)
    np.testing.assert_array_equal(by_class[:, c4], allowed[:, f4] | allowed[:, f8])
    np.testing.assert_array_equal(pairs_by_class[0, c4, 1, c4],
                                  compatible[0, [f4, f8]][:, 1, [f4, f8]].any())
    single = int(np.flatnonzero(reps == top)[0])
    np.testing.assert_array_equal(by_class[:, single], allowed[:, top])
    # Each sensed front face may be either; the top is the top.
    everything = np.ones(m, dtype=bool)
    assert pr.class_members([f4, f4, top], members, allowed, compatible, None) == [
        (f4, f4, top), (f4, f8, top), (f8, f4, top), (f8, f8, top)]
    assert pr.class_members([None, f4, top], members, allowed, compatible, everything) == [
        (None, f4, top), (None, f8, top)]
    not_f8 = everything.copy()
    not_f8[f8] = False
    assert pr.class_members([None, f4, top], members, allowed, compatible, not_f8) == [
        (None, f4, top)]
    barred = compatible.copy()
    barred[0, f8, 1, f4] = barred[1, f4, 0, f8] = False
    assert pr.class_members([f4, f4, None], members, allowed, barred, None) == [
        (f4, f4, None), (f4, f8, None), (f8, f8, None)]
    # Features alone are their own classes and tables.
    box = MODELS["box"]
    box_allowed, box_compatible = tables(box, sensed[:1], {}, q1)
    reps, members, (same, same_pairs) = pr.class_tables(box.classes, box_allowed, box_compatible)
    assert members is None and same is box_allowed and same_pairs is box_compatible
    np.testing.assert_array_equal(reps, np.arange(len(box.features)))


def test_coplanar_faces_are_one_branch_and_their_support_points_tell_them_apart(rng):
    """The T block's top, a crossbar face towards the stem and the stem's side, sensed on
    the table: both crossbar faces are interpretations of the sensed one, grown once and
    located once; only its support points, on one of them, keep one hypothesis."""
    t_block = MODELS["t_block"]
    pose = syn.random_resting_pose(rng)
    sensed = [syn.observe(t_block, n, pose, rng) for n in ("face_1", "face_4", "face_3")]
    locator = Locator(t_block, sensed, None, TABLE)
    leaves, _nodes = RECOGNIZER.search(t_block, sensed, sensed_pairs(sensed), locator)
    full = {tuple(t_block.features[a].name for a in p): pose for p, pose in leaves
            if None not in p}
    assert {("face_1", "face_4", "face_3"), ("face_1", "face_8", "face_3")} <= set(full)
    assert full["face_1", "face_4", "face_3"] is full["face_1", "face_8", "face_3"]
    calls = []
    counted = Locator(t_block, sensed, None, TABLE)
    counted.locate = lambda *a, **k: calls.append(a) or Locator.locate(counted, *a, **k)
    located = {}
    start = full["face_1", "face_4", "face_3"]
    right = tuple(t_block.index[n] for n in ("face_1", "face_4", "face_3"))
    twin = tuple(t_block.index[n] for n in ("face_1", "face_8", "face_3"))
    (hyp,) = RECOGNIZER._hypotheses(t_block, sensed, right, counted, start, located)
    assert hyp.pairings == ("face_1", "face_4", "face_3") and len(calls) == 1
    assert RECOGNIZER._hypotheses(t_block, sensed, twin, counted, start, located) == []
    assert len(calls) == 1 and len(located) == 1
    # Without a start, each interpretation is located from its own guesses.
    assert RECOGNIZER._hypotheses(t_block, sensed, twin, counted, None, located) == []
    assert len(calls) == 2 and len(located) == 1
    result = RECOGNIZER.recognize(sensed, None, TABLE, models=["t_block"])
    assert result.best.pairings == ("face_1", "face_4", "face_3")
    assert ("face_1", "face_8", "face_3") not in {h.pairings for h in result.hypotheses}


def test_a_pairing_that_leaves_a_later_feature_no_candidate_is_not_grown():
    """The box's top, then a vertex 10 cm above the table that is no vertex of the box:
    with no null branch left, the top's branch has nothing below it and is not grown (the
    root alone); with one, the top and then the vertex to the null branch."""
    sensed = [exact_feature("face_1"), exact_feature("vertex_4", move=[0, 0, 0.04, 0, 0, 0])]
    sensed[1] = SensedFeature(sp.VERTEX, sensed[1].x, np.diag([1e-6] * 3 + [1.0] * 3))
    strict = Recognizer(MODELS, max_nulls=0, footprint_outlier=0.0).recognize(
        sensed, BOX_FOOTPRINT, TABLE, models=["box"])
    assert strict.nodes_expanded == 1 and strict.hypotheses == ()
    loose = Recognizer(MODELS, max_nulls=1, footprint_outlier=0.0).recognize(
        sensed, BOX_FOOTPRINT, TABLE, models=["box"])
    assert loose.nodes_expanded == 3
    assert [h.pairings for h in loose.hypotheses] == [("face_1", None)]


def test_the_tree_expands_the_nodes_it_says():
    """One top face of the box: with the footprint and the support, one located start (the
    box's half turn makes yaw and yaw + pi one), the root, its one candidate (the top) and
    the null child when allowed; without them, the root, one child per orbit of the box's
    planes under its symmetries (top/base, +-y, +-x: 3) and the null child. (The
    footprint trusted: its null branch searches the tree once more.)"""
    top = [exact_feature("face_1")]
    for nulls, located, free in ((0, 2, 4), (1, 3, 5), (2, 3, 5)):
        r = Recognizer(MODELS, max_nulls=nulls, footprint_outlier=0.0)
        result = r.recognize(top, BOX_FOOTPRINT, TABLE, models=["box"])
        assert result.nodes_expanded == located
        assert {h.model for h in result.hypotheses} == {"box"}
        assert r.recognize(top, models=["box"]).nodes_expanded == free
    assert 0.0 < result.seconds < 10.0


def test_the_support_alone_merges_only_the_symmetries_that_keep_the_base_down():
    """The T block's other symmetry turns it over: on the table, a sensed side face may be
    each of its eight side faces, eight interpretations."""
    model = MODELS["t_block"]
    side = exact_feature("face_3", model="t_block")
    locator = Locator(model, [side], None, TABLE)
    leaves, _nodes = RECOGNIZER.search(model, [side], {}, locator)
    sides = {model.features[i].name for i in model.by_kind[sp.PLANE]} - {"face_0", "face_1"}
    assert sorted(model.features[p[0]].name for p, _ in leaves) == sorted(sides)


def test_the_scores_are_the_laplace_evidence_by_hand():
    """With the prior alone, the six measurements (footprint, support) fix the six dof of the
    location: the evidence is that of the broad prior, -1/2 log det(2 pi I) = -3 log(2 pi), for
    every model, less log 2 for each of the two poses of a model a half turn does not map onto
    itself (the prior's share of each). A top face more measures what the support measures (height,
    roll, pitch): -3 log(2 pi) - 1/2 log det(2 pi (R_support + R_face)); moved up by 2 mm (its std
    and the height's 1 mm each), chi^2 = 4 / 2 less half that, and the face's own Mahalanobis
    distance at the compromise is 1. (To 2e-3: the broad prior.)"""
    recognizer = Recognizer(MODELS, footprint_outlier=0.0)           # the footprint trusted
    alone = recognizer.recognize([], BOX_FOOTPRINT, TABLE)
    assert len(alone.hypotheses) > len(LIBRARY.names())
    for h in alone.hypotheses:
        share = 0.0 if MODELS[h.model].half_turn else np.log(2.0)
        assert h.score == pytest.approx(-3 * np.log(2 * np.pi) - share, abs=2e-3)
        assert h.pairings == () and h.mahalanobis2 == 0.0
    r_support = np.diag([TABLE.height_std**2] + [TABLE.tilt_std**2] * 2)
    r_face = np.diag(syn.STD[sp.PLANE][[2, 3, 4]] ** 2)
    expected = -3 * np.log(2 * np.pi) - 0.5 * np.linalg.slogdet(
        2 * np.pi * (r_support + r_face))[1]
    for dz, chi2_, face_d2 in ((0.0, 0.0, 0.0), (0.002, 2.0, 1.0)):
        top = exact_feature("face_1", move=[0, 0, dz, 0, 0, 0])
        result = recognizer.recognize([top], BOX_FOOTPRINT, TABLE, models=["box"])
        assert len(result.hypotheses) == 1 and result.best.probability == 1.0
        assert result.best.pairings == ("face_1",)
        assert result.best.score == pytest.approx(expected - chi2_ / 2, abs=2e-3)
        assert result.best.mahalanobis2 == pytest.approx(face_d2, abs=1e-6)


def test_the_footprints_null_branch_scores_log_its_prior_and_log_one_less_it():
    """Trusted, a hypothesis scores as with the footprint always trusted plus log(1 -
    footprint_outlier); taking it for a gross error, as with the footprint OUTLIER_SCALE
    times wider, trusted, plus log footprint_outlier. The top alone and the footprint
    right: both searches put the box at one place, one answer: the trusted one's, their
    evidence summed; every face but the base and the footprint 30 mm off: the trusted
    search loses the box, the null branch's is the wider footprint's box."""
    def widened(fp):
        return replace(fp, cov=fp.cov * OUTLIER_SCALE**2, size_std=fp.size_std * OUTLIER_SCALE)

    trusting = Recognizer(MODELS, footprint_outlier=0.0)
    top = [exact_feature("face_1")]
    only = trusting.recognize(top, BOX_FOOTPRINT, TABLE, models=["box"])
    wide = trusting.recognize(top, widened(BOX_FOOTPRINT), TABLE, models=["box"])
    both = Recognizer(MODELS, footprint_outlier=0.01).recognize(top, BOX_FOOTPRINT, TABLE,
                                                                models=["box"])
    assert len(both.hypotheses) == 1 and not both.best.footprint_left_out
    assert both.best.score == pytest.approx(np.logaddexp(only.best.score + np.log(0.99),
                                                         wide.best.score + np.log(0.01)),
                                            abs=1e-9)
    assert np.array_equal(both.best.x, only.best.x)
    # Its two branches kept, each with its own score (the belief weighs them apart).
    assert [(b.footprint_left_out, b.score) for b in both.best.branches] == [
        (False, pytest.approx(only.best.score + np.log(0.99), abs=1e-9)),
        (True, pytest.approx(wide.best.score + np.log(0.01), abs=1e-9))]
    faces = [exact_feature(name) for name in faces_but_base(MODELS["box"])]
    off = replace(BOX_FOOTPRINT, x=BOX_FOOTPRINT.x + 0.03)
    widened = trusting.recognize(faces, widened(off), TABLE, models=["box"])
    result = Recognizer(MODELS, footprint_outlier=0.01).recognize(faces, off, TABLE,
                                                                  models=["box"])
    left_out = [h for h in result.hypotheses if h.footprint_left_out]
    assert len(left_out) == 1 and result.best is left_out[0]
    assert result.best.score == pytest.approx(widened.best.score + np.log(0.01), abs=1e-9)
    assert np.allclose(result.best.x, widened.best.x, atol=1e-9)
    # No feature: no null branch (nothing to tell a gross error by).
    assert not any(h.footprint_left_out for h in Recognizer(MODELS).recognize(
        [], BOX_FOOTPRINT, TABLE).hypotheses)


def test_a_footprint_grossly_off_is_left_out_and_the_features_locate_the_object(rng):
    """Every face of the box but its base, exact, and the footprint 30 mm off (six of its
    5 mm deviations): trusted, it fails the box at its place (its gate), and the best left
    is elsewhere; with its null branch the box is found where the faces put it, the
    footprint taken for a gross error (the chamfered box, its chamfer unsensed, as likely:
    the wider footprint's size no longer tells them apart). Consistent, the null branch
    holds almost nothing."""
    model = MODELS["box"]
    faces = [exact_feature(name) for name in faces_but_base(model)]
    off = replace(BOX_FOOTPRINT, x=BOX_FOOTPRINT.x + 0.03 * np.cos(1.0),
                  y=BOX_FOOTPRINT.y + 0.03 * np.sin(1.0))
    trusting = Recognizer(MODELS, footprint_outlier=0.0).recognize(faces, off, TABLE)
    assert not any(h.model == "box" and location_nees(model, h, BOX_POSE) < chi2.ppf(
        0.999, 6) for h in trusting.hypotheses)
    result = Recognizer(MODELS, footprint_outlier=0.01).recognize(faces, off, TABLE)
    best = result.best
    assert best.model == "box" and best.footprint_left_out
    assert sum(h.probability for h in result.hypotheses if h.footprint_left_out) > 0.99
    assert location_nees(model, best, BOX_POSE) < chi2.ppf(0.999, 6)
    assert np.linalg.norm(best.x[:2] - BOX_POSE[:2]) < 1e-3
    fine = Recognizer(MODELS, footprint_outlier=0.01).recognize(faces, BOX_FOOTPRINT, TABLE)
    assert not fine.best.footprint_left_out
    assert sum(h.probability for h in fine.hypotheses if h.footprint_left_out) < 1e-3
    # 22 mm off (4.4 deviations): the trusted search keeps the box at its place only by
    # sending a face to the null branch; the null branch's box, there too, explains all
    # five faces and stands for the place.
    near = replace(BOX_FOOTPRINT, x=BOX_FOOTPRINT.x + 0.022)
    best = Recognizer(MODELS, footprint_outlier=0.01).recognize(faces, near, TABLE,
                                                                models=["box"]).best
    assert best.footprint_left_out and None not in best.pairings
    assert location_nees(model, best, BOX_POSE) < chi2.ppf(0.999, 6)


def test_the_features_covariance_is_the_location_without_the_footprint():
    """Exact faces and an exact footprint (the L block's, its centroid off the model
    frame's origin): the location fitted with the footprint, its information less the
    footprint's, is the covariance of the fit without it, to 1e-6 relative; without a
    footprint, the covariance itself."""
    model = MODELS["l_block"]
    top = next(f.name for f in model.model.faces if f.normal[2] > 0.5)
    side = next(f.name for f in model.model.faces if abs(f.normal[2]) < 1e-9)
    faces = [exact_feature(name, model="l_block") for name in (top, side)]
    pairs = [(0, model.index[top]), (1, model.index[side])]
    centroid = sp.oplus(BOX_POSE, [*model.model.footprint_origin, 0.0, 0.0, 0.0, 0.0])
    assert np.linalg.norm(centroid[:2] - BOX_POSE[:2]) > 0.04
    exact = Footprint(centroid[0], centroid[1], BOX_POSE[5], FOOTPRINT_COV)
    with_fp = Locator(model, faces, exact, TABLE).locate(pairs)[0]
    assert np.allclose(with_fp[0], BOX_POSE, atol=1e-9)
    without = Locator(model, faces, None, TABLE)
    alone = without.locate(pairs, start=(sp.angles_to_rotation(with_fp[0][3:]),
                                         with_fp[0][:3]))[0]
    got = Locator(model, faces, exact, TABLE).sensed_covariance(with_fp[0], with_fp[1])
    assert np.allclose(got, alone[1], rtol=1e-6, atol=1e-12)
    # Along the side nothing but the footprint fixes the box.
    assert np.sqrt(np.linalg.eigvalsh(got[:3, :3]).max()) > 0.5
    assert np.sqrt(np.linalg.eigvalsh(with_fp[1][:3, :3]).max()) < 0.01
    assert without.sensed_covariance(alone[0], alone[1]) is alone[1]


def test_an_interpretation_passes_the_joint_gate_of_its_dof():
    """The top face, the footprint and the support: 9 residuals, 6 taken by the location,
    so the joint gate has 3 dof; a cost c lowers the score by c / 2 exactly."""
    box = MODELS["box"]
    sensed = [exact_feature("face_1")]
    locator = Locator(box, sensed, BOX_FOOTPRINT, TABLE)
    pairs = [(0, box.index["face_1"])]
    x, cov, residuals, cost, prob = locator.locate(pairs)[0]
    assert len(residuals) == 9
    verify = RECOGNIZER._verified
    clean = verify(box, sensed, (pairs[0][1],), pairs, locator, (x, cov, residuals, cost, prob))
    for c in (RECOGNIZER.thresholds[3] - 1e-6, 0.5 * sum(RECOGNIZER.thresholds[2:4])):
        hyp = verify(box, sensed, (pairs[0][1],), pairs, locator, (x, cov, residuals, c, prob))
        assert hyp.score == pytest.approx(clean.score - (c - cost) / 2, rel=1e-12)
        assert hyp.probability == 0.0 and hyp.pairings == ("face_1",)
    assert verify(box, sensed, (pairs[0][1],), pairs, locator,
                  (x, cov, residuals, RECOGNIZER.thresholds[3] + 1e-6, prob)) is None


def test_a_joint_step_is_the_ekf_update_in_its_information_form():
    """From the located start (footprint and support), the top face 1 mm high and turned
    4 mrad: its squared distance is about (1 / sqrt(2))^2 + (4 / (5 sqrt(2)))^2 = 0.82 (it
    and the support err alike), and the step is the EKF's, P' = (P^-1 + J^T R^-1 J)^-1;
    a side face is far outside its gate."""
    box = MODELS["box"]
    sensed = [exact_feature("face_1", move=[0, 0, 0.001, 0.004, 0, 0])]
    locator = Locator(box, sensed, BOX_FOOTPRINT, TABLE)
    (state,) = RECOGNIZER._root_states(box, locator)
    r, t, p, d2_sum, dof_sum = state
    assert (d2_sum, dof_sum) == (0.0, 0)
    top, side = box.index["face_1"], box.index["face_3"]
    assert RECOGNIZER._joint(locator, 0, [], state) == []
    children = RECOGNIZER._joint(locator, 0, [top, side], state)
    assert [a for a, _ in children] == [top]
    r1, t1, p1, d2, dof = children[0][1]
    assert dof == 3 and d2 == pytest.approx(0.5 + 0.32, rel=0.02)
    i, j = np.array([0]), np.array([top])
    res = locator.pairing_residuals(sp.PLANE, i, j, r, t)[0]
    jac = locator.pairing_jacobian(sp.PLANE, i, j, r, t)[0]
    noise = locator.noise[0][0]
    assert d2 == pytest.approx(res @ np.linalg.solve(noise + jac @ p @ jac.T, res), rel=1e-9)
    info = np.linalg.inv(p) + jac.T @ np.linalg.solve(noise, jac)
    np.testing.assert_allclose(p1, np.linalg.inv(info), rtol=1e-6, atol=1e-14)
    np.testing.assert_array_equal(p1, p1.T)
    step = -np.linalg.solve(info, jac.T @ np.linalg.solve(noise, res))
    np.testing.assert_allclose(t1, t + r @ step[:3], atol=1e-12)
    np.testing.assert_allclose(r1, r @ sp.rotation_vector_to_matrix(step[3:]), atol=1e-12)
    # The running distance adds up; past 399 dof, the gate is that of 399.
    gates = RECOGNIZER.thresholds
    mid = 0.5 * (gates[398] + gates[399])
    (a, (*_, total, dof)), = RECOGNIZER._joint(locator, 0, [top], (r, t, p, mid - d2, 400))
    assert a == top and dof == 403 and total == pytest.approx(mid, rel=1e-12)
    assert RECOGNIZER._joint(locator, 0, [top], (r, t, p, gates[399] - d2 + 1e-6, 400)) == []


def test_the_unary_tests_bound_an_edges_length_and_a_faces_extent():
    """A sensed length is a lower bound of the model edge's (16, 12 or 6 cm), to sqrt(q1)
    of its std; the largest distance between a plane's support points, of the face's
    (20 cm for the top and the base, less for the sides)."""
    box = MODELS["box"]
    edge = exact_feature(sorted(box_edges(True, 0.06, along=0))[0])
    long_edges = {box.features[i].name for i in box.by_kind[sp.EDGE]
                  if box.features[i].length > 0.15}
    margin = np.sqrt(Q1) * length_std(edge)
    for length, want in ((0.1, {n for n in box_edges(True) | box_edges(False)
                                if box.features[box.index[n]].length > 0.1}),
                         (0.16 + 0.9 * margin, long_edges), (0.16 + 1.1 * margin, set()),
                         (0.2, set())):
        f = SensedFeature(sp.EDGE, edge.x, edge.cov, length)
        ok = unary(box, f, Q1)
        assert names_of(box, ok, sp.EDGE) == want and ok.sum() == len(want)
    top = exact_feature("face_1", std=[0.002, 0.002, 0.0015, 0.005, 0.005, 0.1])
    margin = np.sqrt(Q1) * np.sqrt(2) * 0.0015
    for extent, want in ((0.15, {"face_0", "face_1", "face_2", "face_4"}),
                         (0.2 + 0.9 * margin, {"face_0", "face_1"}),
                         (0.2 + 1.1 * margin, set())):
        points = np.array([[0.0, 0.0, 0.26], [extent, 0.0, 0.26]])
        f = SensedFeature(sp.PLANE, top.x, top.cov, 0.0, points)
        ok = unary(box, f, Q1)
        assert names_of(box, ok, sp.PLANE) == want and ok.sum() == len(want)
    # one support point, or a length of 0: no bound; a vertex may be any vertex
    f = SensedFeature(sp.PLANE, top.x, top.cov, 0.0, points[:1])
    assert names_of(box, unary(box, f, Q1), sp.PLANE) == set(faces_but_base(box)) \
        | {"face_0"}
    ok = unary(box, exact_feature("vertex_0"), Q1)
    np.testing.assert_array_equal(np.flatnonzero(ok), box.by_kind[sp.VERTEX])


def _fixed_point(k, lever0, base, s):
    """d with d^2 = k q1 (base + (lever0 + d)^2 s): a shift k times its gate, the lever of
    the footprint's yaw growing with it."""
    d = 0.0
    for _ in range(100):
        d = np.sqrt(k * Q1 * (base + (lever0 + d) ** 2 * s))
    return d


def _outward(f) -> np.ndarray:
    """The horizontal unit vector from the footprint's centre to ``f``'s origin."""
    v = f.x[:2] - [BOX_FOOTPRINT.x, BOX_FOOTPRINT.y]
    return np.r_[v / np.linalg.norm(v), 0.0]


PLANE_STD = np.array([0.002, 0.002, 0.0015, 0.004, 0.006, 0.1])
EDGE_STD = np.array([0.002, 0.001, 0.0015, 0.002, 0.010, 0.016])


def _prior_cases():
    """(sensed feature, factor k of its gate, the box's candidates it leaves): each test of
    the support and the footprint, the feature moved k = 0.9 (it passes) or 1.1 (it fails)
    times the gate of that test, the others passed."""
    box = MODELS["box"]
    h2, t2 = TABLE.height_std**2, TABLE.tilt_std**2
    yaw2, xy2 = FOOTPRINT_COV[2, 2], FOOTPRINT_COV[0, 0]
    g2 = float(chi2.isf(chi2.sf(Q1, 1), 2))          # 2 dof: the tilt of an upright axis
    p_ang = 0.5 * (PLANE_STD[3] ** 2 + PLANE_STD[4] ** 2)
    e_ang = 0.5 * (EDGE_STD[4] ** 2 + EDGE_STD[5] ** 2)
    e_pos = 0.5 * (EDGE_STD[1] ** 2 + EDGE_STD[2] ** 2)
    top = exact_feature("face_1", PLANE_STD)
    side = exact_feature("face_2", PLANE_STD)
    out_side = _outward(side)
    in_side = np.cross([0.0, 0.0, 1.0], out_side)
    x_edges = box_edges(True, 0.06, along=0)
    name = sorted(x_edges)[0]
    mid = exact_feature(name, EDGE_STD, move=[0.08, 0, 0, 0, 0, 0])
    out_edge = _outward(mid)
    vertical = box_edges(False)
    upright = exact_feature(sorted(vertical)[0], EDGE_STD)
    top_vertices = {box.features[i].name for i in box.by_kind[sp.VERTEX]
                    if box.features[i].x[2] > 0.05}
    corner = exact_feature(sorted(top_vertices)[0], [0.0015] * 3 + [0.0] * 3)
    pair = {"face_2", "face_4"}          # the -y and +y sides: one yaw modulo pi, one offset
    cases = [(exact_feature("face_0", PLANE_STD), 0, {"face_0"}),       # facing down
             (exact_feature(sorted(box_edges(True, 0.0, along=1))[0], EDGE_STD), 0,
              box_edges(True, 0.0, along=1))]
    for k in (0.9, 1.1):
        def keep(names, k=k):
            return names if k < 1 else set()
        cases += [
            (turned(top, [1, 0, 0], np.sqrt(k * g2 * (p_ang + t2))), k, keep({"face_1"})),
            (turned(side, in_side, np.sqrt(k * Q1 * (p_ang + t2))), k, keep(pair)),
            (shifted(top, [0, 0, np.sqrt(k * Q1 * (PLANE_STD[2] ** 2 + h2))]), k,
             keep({"face_1"})),
            (turned(side, [0, 0, 1], np.sqrt(k * Q1 * (p_ang + yaw2))), k, keep(pair)),
            (shifted(side, _fixed_point(k, 0.06, PLANE_STD[2] ** 2 + xy2, p_ang + yaw2)
                     * out_side), k, keep(pair)),
            (turned(mid, out_edge, np.sqrt(k * Q1 * (e_ang + t2))), k, keep(x_edges)),
            (shifted(mid, [0, 0, np.sqrt(k * Q1 * (e_pos + h2))]), k, keep(x_edges)),
            (turned(mid, [0, 0, 1], np.sqrt(k * Q1 * (e_ang + yaw2))), k, keep(x_edges)),
            (shifted(mid, _fixed_point(k, 0.06, e_pos + xy2, e_ang + yaw2) * out_edge), k,
             keep(x_edges)),
            (turned(upright, [1, 0, 0], np.sqrt(k * g2 * (e_ang + t2))), k, keep(vertical)),
            (shifted(upright, np.sqrt(k * Q1 * (e_pos + xy2)) * _outward(upright)), k,
             keep(vertical)),
            (shifted(corner, [0, 0, np.sqrt(k * Q1 * (0.0015**2 + h2))]), k,
             keep(top_vertices)),
            (shifted(corner, np.sqrt(k * Q1 * (0.0015**2 + xy2)) * _outward(corner)), k,
             keep(top_vertices)),
        ]
    return cases


def test_each_prior_test_passes_inside_its_gate_and_fails_outside():
    box = MODELS["box"]
    for n, (f, k, want) in enumerate(_prior_cases()):
        ok = prior_unary(box, f, BOX_FOOTPRINT, TABLE, Q1)
        assert names_of(box, ok, f.kind) == want, (n, k)
        others = np.setdiff1d(np.arange(len(box.features)), box.by_kind[f.kind])
        assert ok[others].all()
    # Without the footprint, only the support's tests: the four sides, the four top
    # x and y edges; without the support, none.
    side, edge = exact_feature("face_2", PLANE_STD), exact_feature("edge_4_5", EDGE_STD)
    assert names_of(box, prior_unary(box, side, None, TABLE, Q1), sp.PLANE) == \
        {"face_2", "face_3", "face_4", "face_5"}
    assert names_of(box, prior_unary(box, edge, None, TABLE, Q1), sp.EDGE) == \
        box_edges(True, 0.06)
    assert prior_unary(box, side, BOX_FOOTPRINT, None, Q1).all()


def test_the_footprints_yaw_tests_a_side_whose_normal_is_along_world_x():
    """The box square to world x (yaw 0, so a side's normal is along x, nothing along y):
    its side sensed as is passes the footprint's tests as itself; turned 0.3 rad about
    the vertical, past the 5 deg the yaw allows, it is no face of the box."""
    pose = np.array([0.6, 0.05, 0.20, 0.0, 0.0, 0.0])
    footprint = Footprint(0.6, 0.05, 0.0, FOOTPRINT_COV)
    box = MODELS["box"]
    planes = [f.name for f in box.features if f.kind == sp.PLANE]
    side = next(n for n in planes if abs(sp.angles_to_rotation(
        exact_feature(n, PLANE_STD, pose=pose).x[3:])[0, 2]) > 1 - 1e-9)
    f = exact_feature(side, PLANE_STD, pose=pose)
    assert abs(sp.angles_to_rotation(f.x[3:])[1, 2]) < 1e-9          # no y in its normal
    assert side in names_of(box, prior_unary(box, f, footprint, TABLE, Q1), sp.PLANE)
    off = turned(f, [0, 0, 1], 0.3)
    assert names_of(box, prior_unary(box, off, footprint, TABLE, Q1), sp.PLANE) == set()
    assert names_of(box, prior_unary(box, off, None, TABLE, Q1), sp.PLANE) >= {side}


def test_of_two_hypotheses_at_one_location_the_better_stays():
    box = MODELS["box"]
    turned_x = sp.oplus(BOX_POSE, [0, 0, 0, 0, 0, np.pi])      # the box's half turn
    h = [Hypothesis("box", x, np.eye(6), (), s)
         for x, s in ((BOX_POSE, 1.0), (turned_x, 2.0), (BOX_POSE, 0.5),
                      (BOX_POSE + [0.1, 0, 0, 0, 0, 0], 0.0))]
    kept = []
    for hyp in h:
        keep(kept, hyp, box, True)
    assert [k.score for k in kept] == [2.0, 0.0]
    assert RECOGNIZER.recognize([], None, TABLE).best is None


# --- location: residuals, weights, starting guesses, Gauss-Newton ---------------------------

def test_a_spurious_features_density_is_its_clutter_density_by_hand():
    """Uniform over a workspace of side w and every direction: a plane's offset and normal
    1 / (4 pi w), an edge's line 1 / (2 pi w^2), a vertex 1 / w^3. Left to the null branch,
    far from the box, each lowers the best score by the log of its density, exactly: the
    location is the same."""
    w = 1.5
    assert clutter_density(sp.PLANE, w) == pytest.approx(1 / (4 * np.pi * w), rel=1e-12)
    assert clutter_density(sp.EDGE, w) == pytest.approx(1 / (2 * np.pi * w**2), rel=1e-12)
    assert clutter_density(sp.VERTEX, w) == pytest.approx(1 / w**3, rel=1e-12)
    r = Recognizer(MODELS, workspace=w)
    sensed = [exact_feature("face_1"), exact_feature("face_2"), exact_feature("face_3")]
    clean = r.recognize(sensed, BOX_FOOTPRINT, TABLE, models=["box"]).best
    far = np.array([0.0, 0.0, 0.9, 0.3, -0.2, 0.1])
    for kind in (sp.PLANE, sp.EDGE, sp.VERTEX):
        spurious = SensedFeature(kind, far, np.diag(syn.STD[kind] ** 2 + 1e-4))
        best = r.recognize([*sensed, spurious], BOX_FOOTPRINT, TABLE, models=["box"]).best
        assert best.pairings == (*clean.pairings, None)
        assert best.score - clean.score == pytest.approx(np.log(clutter_density(kind, w)),
                                                         rel=1e-9)


def test_the_footprints_yaw_wraps_modulo_a_half_turn():
    np.testing.assert_allclose(_wrap_half_turn([0.0, np.pi / 2, 3.0, -np.pi / 2, -3.0]),
                               [0.0, -np.pi / 2, 3.0 - np.pi, -np.pi / 2, np.pi - 3.0],
                               atol=1e-15)
    for yaw in (2.5, -2.5, 0.3):
        assert yaw_of(sp.angles_to_rotation([0.0, 0.0, yaw])) == pytest.approx(yaw, rel=1e-12)


def test_the_residuals_are_zero_at_the_truth_and_what_a_move_makes_them():
    """Three faces, the footprint and the support: 15 residuals, 0 at the box's pose; the
    box 1 cm along x, -2 cm along y and 3 mm up, turned 10 mrad about its x (roll) or
    20 mrad about its y (pitch), or by a half turn about z, in the residuals by hand."""
    box = MODELS["box"]
    names = ("face_1", "face_2", "face_3")
    sensed = [exact_feature(n) for n in names]
    locator = Locator(box, sensed, BOX_FOOTPRINT, TABLE)
    prob = locator.problem([(k, box.index[n]) for k, n in enumerate(names)])
    r, t = sp.angles_to_rotation(BOX_POSE[3:]), BOX_POSE[:3]
    res = locator.residuals(prob, r, t)
    assert res.shape == (15,)
    np.testing.assert_allclose(res, 0.0, atol=1e-12)
    moved = locator.residuals(prob, r, t + [0.01, -0.02, 0.003])
    np.testing.assert_allclose(moved[9:], [0.01, -0.02, 0.0, 0.003, 0.0, 0.0], atol=1e-12)
    assert abs(moved[0]) == pytest.approx(0.003, rel=1e-9)          # the top's offset
    np.testing.assert_allclose(moved[1:3], 0.0, atol=1e-12)          # its normal, unmoved
    for axis, k in (([0.01, 0, 0], 13), ([0, 0.02, 0], 14)):
        tilted = locator.residuals(prob, r @ sp.rotation_vector_to_matrix(axis), t)
        assert tilted[k] == pytest.approx(sum(axis), rel=1e-6)
        assert abs(tilted[11]) < 1e-3 and tilted[12] == pytest.approx(0.0, abs=1e-12)
        # the box's footprint centre is its frame's origin: a turn about it moves it not
        np.testing.assert_allclose(tilted[9:11], 0.0, atol=1e-12)
    half = locator.residuals(prob, r @ sp.rotation_vector_to_matrix([0, 0, np.pi]), t)
    np.testing.assert_allclose(half[9:], 0.0, atol=1e-12)            # yaw modulo pi
    vertices = Locator(box, [exact_feature("vertex_0")])
    p = vertices.problem([(0, box.index["vertex_0"])])
    np.testing.assert_allclose(vertices.residuals(p, r, t + [0.0, 0.0, 0.002]),
                               sp.angles_to_rotation(vertices.sensed[0].x[3:]).T
                               @ [0.0, 0.0, 0.002], atol=1e-12)
    assert Locator(box, []).residuals(Locator(box, []).problem([]), r, t).shape == (0,)


def test_the_footprint_residual_of_a_model_whose_footprint_is_off_its_frame():
    """The T block's footprint centre is at (8, 7.4) cm in its frame: at its pose, it is
    there in the world, and the residual is 0."""
    model = MODELS["t_block"]
    origin = model.model.footprint_origin
    locator_ = Locator(model, [], Footprint(0.0, 0.0, 0.0, FOOTPRINT_COV))
    np.testing.assert_array_equal(locator_.m_footprint, [origin[0], origin[1], 0.0])
    r = sp.angles_to_rotation(BOX_POSE[3:] + [0.02, -0.01, 0.0])
    c = BOX_POSE[:3] + r @ [origin[0], origin[1], 0.0]
    locator_ = Locator(model, [], Footprint(c[0], c[1], 0.4, FOOTPRINT_COV))
    res = locator_.residuals(locator_.problem([]), r, BOX_POSE[:3])
    np.testing.assert_allclose(res, 0.0, atol=1e-12)


def test_the_weights_are_the_inverse_covariances_block_by_block():
    box = MODELS["box"]
    sensed = [exact_feature("vertex_0"), exact_feature("face_1", PLANE_STD)]
    locator = Locator(box, sensed, BOX_FOOTPRINT, TABLE)
    prob = locator.problem([(0, box.index["vertex_0"]), (1, box.index["face_1"])])
    assert prob["pairs"] == [(1, box.index["face_1"]), (0, box.index["vertex_0"])]
    np.testing.assert_array_equal(prob[sp.PLANE][0], [1])
    np.testing.assert_array_equal(prob[sp.VERTEX][1], [box.index["vertex_0"]])
    assert len(prob[sp.EDGE][0]) == 0
    w, logdets = prob["weights"], prob["logdets"]
    plane = PLANE_STD[[2, 3, 4]] ** 2
    vertex = np.full(3, syn.STD[sp.VERTEX][0] ** 2)
    support = np.array([TABLE.height_std, TABLE.tilt_std, TABLE.tilt_std]) ** 2
    expected = np.zeros((12, 12))
    expected[:3, :3] = np.diag(1 / plane)
    expected[3:6, 3:6] = np.diag(1 / vertex)
    expected[6:9, 6:9] = np.linalg.inv(FOOTPRINT_COV)
    expected[9:, 9:] = np.diag(1 / support)
    np.testing.assert_allclose(w, expected, rtol=1e-9)
    np.testing.assert_allclose(logdets, [np.sum(np.log(2 * np.pi * v)) for v in
                                         (plane, vertex, np.diag(FOOTPRINT_COV), support)],
                               rtol=1e-12)
    w, logdets = Locator(box, sensed).weights([])
    assert w.shape == (0, 0) and logdets == []


@pytest.mark.parametrize(("off", "far"), [(0.0, False), (np.pi / 2, False), (0.0, True)])
def test_the_jacobian_of_every_kind_without_the_support(off, far):
    """A face, an edge and a vertex, and the footprint alone; the footprint's yaw a
    quarter turn off too, where its residual wraps (modulo a half turn); and far from the
    truth (0.5 rad, 5 cm), where no term of the derivative is negligible."""
    box = MODELS["box"]
    pose = BOX_POSE
    names = ("face_2", "edge_4_5", "vertex_2")
    sensed = [exact_feature(n, pose=pose) for n in names]
    fp = Footprint(pose[0], pose[1], pose[5] + off, FOOTPRINT_COV)
    locator = Locator(box, sensed, fp)
    prob = locator.problem([(k, box.index[n]) for k, n in enumerate(names)])
    r = sp.angles_to_rotation(pose[3:] + ([0.3, -0.4, 0.5] if far else [0.01, -0.02, 0.0]))
    t = pose[:3] + ([0.05, -0.04, 0.03] if far else [0.003, -0.002, 0.004])
    if not far:
        assert abs(locator.residuals(prob, r, t)[-1]) == pytest.approx(off, abs=0.03)
    analytic, numeric = locator.jacobian(prob, r, t), locator.numeric_jacobian(prob, r, t)
    assert analytic.shape == (3 + 4 + 3 + 3, 6)
    np.testing.assert_array_less(np.abs(analytic - numeric), 1e-6)
    for kind in (sp.PLANE, sp.EDGE, sp.VERTEX):        # each kind's, linearized together
        i, j = prob[kind]
        res_k, jac_k = locator.pairing_linearized(kind, i, j, r, t)
        assert res_k.shape == (1, len(sp.BOUND_COMPONENTS[kind]))
        np.testing.assert_allclose(res_k, locator.pairing_residuals(kind, i, j, r, t),
                                   rtol=0, atol=1e-12)
        np.testing.assert_array_equal(jac_k, locator.pairing_jacobian(kind, i, j, r, t))
    assert Locator(box, []).jacobian(Locator(box, []).problem([]), r, t).shape == (0, 6)


def test_gauss_newton_converges_to_the_truth_from_near_it():
    box = MODELS["box"]
    names = ("face_1", "face_2", "face_3")
    sensed = [exact_feature(n) for n in names]
    locator = Locator(box, sensed, BOX_FOOTPRINT, TABLE)
    prob = locator.problem([(k, box.index[n]) for k, n in enumerate(names)])
    r0 = sp.angles_to_rotation(BOX_POSE[3:] + [0.02, -0.03, 0.05])
    t0 = BOX_POSE[:3] + [0.01, -0.01, 0.005]
    r, t, cost, info = locator.refine(prob, r0, t0)
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-9)
    np.testing.assert_allclose(r, sp.angles_to_rotation(BOX_POSE[3:]), atol=1e-9)
    assert cost < 1e-12
    jac = locator.jacobian(prob, r, t)
    np.testing.assert_allclose(info, jac.T @ prob["weights"] @ jac + np.eye(6), rtol=1e-9)
    r1, t1, cost1, _ = locator.refine(prob, r0, t0, iterations=0)     # no step taken
    assert np.array_equal(r1, r0) and np.array_equal(t1, t0)
    res = locator.residuals(prob, r0, t0)
    assert cost1 == pytest.approx(res @ prob["weights"] @ res, rel=1e-12) and cost1 > 1.0
    r2, t2, _, _ = locator.refine(prob, r0, t0, iterations=1)        # one step, not there
    assert 1e-6 < np.linalg.norm(t2 - BOX_POSE[:3]) < np.linalg.norm(t0 - BOX_POSE[:3])


def test_the_starting_guesses_the_pairings_allow():
    box = MODELS["box"]
    top, side, front = (exact_feature(n) for n in ("face_1", "face_2", "face_3"))
    pairs = [(0, box.index["face_1"]), (1, box.index["face_2"])]
    truth = sp.angles_to_rotation(BOX_POSE[3:])
    # Two faces fix the rotation: one guess, the truth; three faces the translation too,
    # wherever on them their frames were sensed (the free components: along the face and
    # about its normal).
    (r, t), = Locator(box, [top, side]).guesses(pairs)
    np.testing.assert_allclose(r, truth, atol=1e-12)
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-6)
    names = ("face_1", "face_2", "face_3")
    slid = [exact_feature(n, move=[0.02 * k, -0.01, 0, 0, 0, 0.7 * k])
            for k, n in enumerate(names, 1)]
    (r, t), = Locator(box, slid).guesses([(k, box.index[n]) for k, n in enumerate(names)])
    np.testing.assert_allclose(r, truth, atol=1e-12)
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-6)
    # The top alone: turned to the footprint's yaw and its half turn (to the nearest of 72
    # turns, 25 deg for 0.4 rad), at the footprint's centre and the support's height.
    guesses = Locator(box, [top], BOX_FOOTPRINT, TABLE).guesses(pairs[:1])
    assert len(guesses) == 2
    yaws = sorted(yaw_of(r) for r, _ in guesses)
    np.testing.assert_allclose(yaws, [np.radians(25) - np.pi, np.radians(25)], atol=1e-9)
    for r, t in guesses:
        np.testing.assert_allclose(r[:, 2], [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-5)
    # Without the footprint: the top aligned, unturned, weakly at the face's centre.
    (r, t), = Locator(box, [top]).guesses(pairs[:1])
    np.testing.assert_allclose(r, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-6)
    # Nothing: the identity at the origin; the support alone: its height.
    (r, t), = Locator(box, []).guesses([])
    assert np.array_equal(r, np.eye(3)) and np.allclose(t, 0.0, atol=1e-12)
    (r, t), = Locator(box, [], None, TABLE).guesses([])
    assert np.allclose(t, [0.0, 0.0, TABLE.height], atol=1e-6)
    # Two vertices and the support: the rotation from their direction and the vertical.
    v = [(0, box.index["vertex_0"]), (1, box.index["vertex_1"])]
    sensed = [exact_feature("vertex_0"), exact_feature("vertex_1")]
    (r, t), = Locator(box, sensed, None, TABLE).guesses(v)
    np.testing.assert_allclose(r, truth, atol=1e-9)
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-6)
    # Two edges: either way along each, the truth among the guesses.
    names = sorted(box_edges(True, 0.06, along=0))[:1] + sorted(box_edges(False))[:1]
    sensed = [exact_feature(n, move=[0.01 * k, 0, 0, 0.5 * k, 0, 0])   # slid, turned about
              for k, n in enumerate(names, 1)]                       # themselves
    guesses = Locator(box, sensed).guesses([(k, box.index[n]) for k, n in enumerate(names)])
    assert 2 <= len(guesses) <= 4
    (t,) = [t for r, t in guesses if np.allclose(r, truth, atol=1e-9)]
    np.testing.assert_allclose(t, BOX_POSE[:3], atol=1e-6)


def test_locate_gives_up_past_its_cost_and_returns_the_best_first():
    box = MODELS["box"]
    top = exact_feature("face_1", move=[0, 0, 0.002, 0, 0, 0])
    locator = Locator(box, [top], BOX_FOOTPRINT, TABLE)
    pairs = [(0, box.index["face_1"])]
    located = locator.locate(pairs)
    assert len(located) == 2                 # the footprint's yaw and its half turn
    costs = [o[3] for o in located]
    assert costs == sorted(costs) and costs[0] == pytest.approx(2.0, rel=1e-3)
    for x, cov, residuals, cost, prob in located:
        assert x.shape == (6,) and residuals.shape == (9,) and prob["pairs"] == pairs
        np.testing.assert_array_equal(cov, cov.T)
        assert cost == pytest.approx(residuals @ prob["weights"] @ residuals, rel=1e-9)
    assert {round(yaw_of(sp.angles_to_rotation(o[0][3:])) % np.pi, 6) for o in located} == \
        {round(0.4, 6)}
    # The height measured twice, by the face and by the support, 1 mm each: 1 / sqrt(2) mm.
    assert located[0][1][2, 2] == pytest.approx(0.5e-6, rel=1e-3)
    # Of two guesses whose costs differ more than four times, only the better is refined:
    # 1 mm too high costs 2 (the face's and the support's 1 mm), sqrt(4.5) mm 9, sqrt(3.5)
    # mm 7.
    right = sp.angles_to_rotation(BOX_POSE[3:])
    half = sp.angles_to_rotation(BOX_POSE[3:] + [0.0, 0.0, np.pi])
    for dz, count in ((np.sqrt(4.5e-6), 1), (np.sqrt(3.5e-6), 2)):
        guesses = [(right, BOX_POSE[:3] + [0.0, 0.0, 0.001]), (half, BOX_POSE[:3] + [0, 0, dz])]
        exact = Locator(box, [exact_feature("face_1")], BOX_FOOTPRINT, TABLE)
        exact.guesses = lambda _pairs, guesses=guesses: guesses
        assert len(exact.locate(pairs)) == count
    # Each guess costs 4 (2 mm, 1 mm std, the face's): past give_up 3, none is refined.
    assert locator.locate(pairs, give_up=3.0) == []
    assert len(locator.locate(pairs, give_up=5.0)) == 2
    # From a start, that start alone.
    start = (sp.angles_to_rotation(BOX_POSE[3:]), BOX_POSE[:3])
    (x, *_), = locator.locate(pairs, start=start)
    np.testing.assert_allclose(x[:2], BOX_POSE[:2], atol=1e-9)
    assert x[5] == pytest.approx(0.4, abs=1e-9)


def test_a_fit_that_diverges_is_no_location_and_recognition_goes_on():
    """Three sensed side faces and a top, no footprint, no support (a case of the rates
    benchmark without them): the T block's pairing of three of them with face_3, face_4
    and face_1 starts from a rotation whose Gauss-Newton turns a model face square to
    its sensed plane; the normal equations become singular. That fit is no location
    (its cost inf, located nowhere), and the query ends with its hypotheses."""
    model = MODELS["t_block"]
    cov = np.diag([4e-6, 4e-6, 1e-6, 2.5e-5, 2.5e-5, 2.5e-5])
    xs = ([0.7199247821707593, -0.06111699932065164, 0.24545707664973393,
           -1.574691976666857, -0.310540871278559, -2.692964965259755],
          [0.8007394217825907, -0.08497122640311208, 0.24561441004825418,
           -1.5603226293843677, -0.4510253239773941, -1.1383125701163201],
          [0.77372780952376297, -0.036371570107976037, 0.24972914995617737,
           -1.7179184925144371e-04, -1.2280390237967159e-02, 0.74307370612066215])
    sensed = [SensedFeature(sp.PLANE, np.array(x), cov) for x in xs]
    r0 = np.array([[0.9033285158837834, -0.41650944853178773, -0.10255472526874089],
                   [0.3792128603622393, 0.8871736785719027, -0.2629077225664681],
                   [0.20048740341250762, 0.19860197212753025, 0.9593550217411517]])
    t0 = np.array([0.6705801843824256, -0.10600045151950119, 0.17059285800715387])
    locator = Locator(model, sensed)
    pairs = [(0, model.index["face_3"]), (1, model.index["face_4"]),
             (2, model.index["face_1"])]
    prob = locator.problem(pairs)
    *_, cost, info = locator.refine(prob, r0, t0)
    assert cost == np.inf and info.shape == (6, 6)
    # Not refined at all, the information at the start is singular already.
    *_, cost, info = locator.refine(prob, r0, t0, iterations=0)
    assert cost == np.inf and np.linalg.cond(info) > 1e16
    assert locator.locate(pairs, start=(r0, t0)) == []
    result = RECOGNIZER.recognize(sensed, models=["t_block", "box"])
    assert result.nodes_expanded > 0


def test_the_rotation_helpers(rng):
    for _ in range(5):
        a, b = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        r = align(a, b)
        np.testing.assert_allclose(r @ a, b, atol=1e-12)
        angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
        assert angle == pytest.approx(np.arccos(a @ b), rel=1e-9)        # the smallest
        for v in (a, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]):
            n = any_normal(np.asarray(v))
            assert abs(n @ v) < 1e-12 and np.linalg.norm(n) == pytest.approx(1.0)
    z = np.array([0.0, 0.0, 1.0])
    assert np.array_equal(align(z, z), np.eye(3))
    flip = align(z, -z)
    np.testing.assert_allclose(flip @ z, -z, atol=1e-12)
    assert np.linalg.det(flip) == pytest.approx(1.0)
    # The best of 72 turns about the axis: within 2.5 deg of the yaw.
    for yaw in (0.4, -2.0, 3.1):
        r = turned_to_yaw(np.eye(3), z, yaw)
        assert abs(np.angle(np.exp(1j * (yaw_of(r) - yaw)))) <= np.radians(2.5) + 1e-12
    assert turned_to_yaw(flip, z, None) is flip
    # Kabsch: the rotation that maps the directions; a proper one.
    truth = sp.angles_to_rotation(rng.uniform(-np.pi, np.pi, 3))
    dirs = [v / np.linalg.norm(v) for v in rng.normal(size=(3, 3))]
    np.testing.assert_allclose(kabsch([(d, truth @ d) for d in dirs]), truth, atol=1e-12)
    mirrored = kabsch([(d, -(truth @ d)) for d in dirs])
    assert np.linalg.det(mirrored) == pytest.approx(1.0)
    # Spanning: two directions more than 0.1 (the sine) apart.
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    assert not spanning([]) and not spanning([(x, x)]) and not spanning([(x, x), (x, x)])
    assert not spanning([(x, x), (np.array([np.cos(0.09), np.sin(0.09), 0.0]), x)])
    assert spanning([(x, x), (np.array([np.cos(0.11), np.sin(0.11), 0.0]), x)])
    # An unsigned direction either way: two rotations with a signed one, none without.
    assert len(rotations([(z, z)], [(x, x)])) == 2 and rotations([], [(x, x)]) == []
    assert len(rotations([(z, z), (x, x)], [(y, y)])) == 1
    # Inconsistent directions: each sign of the unsigned one, fitted with equal weights.
    zs = np.array([0.05, 0.0, 1.0]) / np.hypot(0.05, 1.0)   # no turn takes z, x to zs, x
    got = rotations([(z, zs)], [(x, x)])
    for r, sign in zip(got, (1.0, -1.0), strict=True):
        np.testing.assert_allclose(r, kabsch([(z, zs), (x, sign * x)]), atol=1e-12)


# --- the compiled box, by hand ------------------------------------------------------------------

def test_the_angles_between_directions_and_between_lines():
    x, y = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                     [np.cos(0.3), np.sin(0.3), 0.0]])
    np.testing.assert_allclose(_angles(x, dirs, lines=False), [[0, np.pi / 2, np.pi, 0.3]],
                               atol=1e-7)
    np.testing.assert_allclose(_angles(dirs, x, lines=True), [[0], [np.pi / 2], [0], [0.3]],
                               atol=1e-7)
    assert _angles(x * (1 + 1e-12), x, lines=False)[0, 0] == 0.0         # clipped, no NaN
    assert _angles(-x * (1 + 1e-12), x, lines=False)[0, 0] == np.pi
    assert _angles(y, x, lines=False).shape == (1, 1)


def test_the_box_compiles_to_its_features_by_kind():
    box = MODELS["box"]
    np.testing.assert_array_equal(box.by_kind[sp.PLANE], np.arange(6))
    np.testing.assert_array_equal(box.by_kind[sp.EDGE], np.arange(6, 18))
    np.testing.assert_array_equal(box.by_kind[sp.VERTEX], np.arange(18, 26))
    assert box.name == "box" and box.model is LIBRARY["box"]
    assert [box.index[f.name] for f in box.features] == list(range(26))
    assert sorted(box.lengths) == [0.06] * 4 + [0.12] * 4 + [0.16] * 4
    np.testing.assert_allclose(sorted(box.diameters), sorted(
        [0.2, 0.2] + [np.hypot(0.12, 0.06)] * 2 + [np.hypot(0.16, 0.06)] * 2))
    for i, f in enumerate(box.features):
        r = sp.angles_to_rotation(f.x[3:])
        if f.kind == sp.PLANE:
            assert f.length == 0.0 and f.face is not None and f.face.name == f.name
            np.testing.assert_allclose(box.axis[sp.PLANE][i], r[:, 2], atol=1e-12)
        elif f.kind == sp.EDGE:
            assert f.diameter == 0.0 and f.face is None and f.length > 0
            np.testing.assert_allclose(box.axis[sp.EDGE][i - 6], r[:, 0], atol=1e-12)
        else:
            assert (f.length, f.diameter, f.face) == (0.0, 0.0, None)
        np.testing.assert_array_equal(box.origin[f.kind][list(box.by_kind[f.kind]).index(i)],
                                      f.x[:3])
    assert box.axis[sp.PLANE].shape == (6, 3) and box.axis[sp.EDGE].shape == (12, 3)
    assert set(box.axis) == {sp.PLANE, sp.EDGE}


def test_the_boxs_pair_tables_by_hand():
    """16 x 12 x 6 cm: the top and the base 6 cm apart, the +-y sides 12, the +-x 16."""
    box = MODELS["box"]
    name = {f.name: k for k, f in enumerate(box.features)}
    base, top, my, px, py, mx = (name[f"face_{k}"] for k in range(6))
    angle, always = box.pairs[sp.PLANE, sp.PLANE]["angle"]
    gap, parallel = box.pairs[sp.PLANE, sp.PLANE]["distance"]
    assert always.all() and angle.shape == (6, 6)
    assert angle[top, base] == pytest.approx(np.pi) and angle[top, px] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(np.diag(angle), 0.0, atol=1e-7)
    assert parallel.sum() == 12 and parallel[top, base] and not parallel[top, px]
    for (i, j), d in (((top, base), 0.06), ((my, py), 0.12), ((px, mx), 0.16),
                      ((base, top), 0.06), ((top, top), 0.0)):
        assert gap[i, j] == pytest.approx(d, abs=1e-12)
    e = {n: name[n] - 6 for n in name if n.startswith("edge")}
    v = {n: name[n] - 18 for n in name if n.startswith("vertex")}
    angle, always = box.pairs[sp.EDGE, sp.EDGE]["angle"]
    gap, parallel = box.pairs[sp.EDGE, sp.EDGE]["distance"]
    # edge_0_1 (bottom, along x at y = -6 cm), edge_2_3 (bottom, along -x at y = +6 cm),
    # edge_4_5 (top, along x at y = -6 cm), edge_6_7 (top, along -x, y = +6 cm)
    a, b, c, d = e["edge_0_1"], e["edge_2_3"], e["edge_4_5"], e["edge_6_7"]
    assert always.all() and angle[a, b] == pytest.approx(0.0, abs=1e-7)
    assert angle[a, e["edge_0_3"]] == pytest.approx(np.pi / 2)
    assert parallel[a, b] and parallel[a, c] and not parallel[a, e["edge_0_3"]]
    assert parallel.sum() == 3 * 16
    for other, want in ((b, 0.12), (c, 0.06), (d, np.hypot(0.12, 0.06)), (a, 0.0)):
        assert gap[a, other] == pytest.approx(want, abs=1e-12)
    angle, _ = box.pairs[sp.EDGE, sp.PLANE]["angle"]
    signed, parallel = box.pairs[sp.EDGE, sp.PLANE]["signed distance"]
    assert angle[a, top] == pytest.approx(np.pi / 2) and angle[a, px] == pytest.approx(0.0)
    assert parallel[a, top] and not parallel[a, px]
    assert signed[a, top] == pytest.approx(-0.06) and signed[a, base] == pytest.approx(0.0)
    assert signed[a, py] == pytest.approx(-0.12) and signed[c, base] == pytest.approx(-0.06)
    signed, always = box.pairs[sp.VERTEX, sp.PLANE]["signed distance"]
    assert always.all() and signed.shape == (8, 6)
    v0, v6 = v["vertex_0"], v["vertex_6"]          # (-8, -6, 0) and (8, 6, 6) cm
    np.testing.assert_allclose(signed[v0], [0.0, -0.06, 0.0, -0.16, -0.12, 0.0], atol=1e-12)
    np.testing.assert_allclose(signed[v6], [-0.06, 0.0, -0.12, 0.0, 0.0, -0.16], atol=1e-12)
    gap, always = box.pairs[sp.VERTEX, sp.EDGE]["distance"]
    assert always.all() and gap.shape == (8, 12)
    assert gap[v0, a] == 0.0 and gap[v0, d] == pytest.approx(np.hypot(0.12, 0.06))
    assert gap[v6, a] == pytest.approx(np.hypot(0.12, 0.06))
    gap, always = box.pairs[sp.VERTEX, sp.VERTEX]["distance"]
    assert always.all() and gap[v0, v0] == 0.0
    assert gap[v0, v6] == pytest.approx(np.sqrt(0.16**2 + 0.12**2 + 0.06**2))
    np.testing.assert_allclose(gap, gap.T)
    assert set(box.pairs) == {(sp.PLANE, sp.PLANE), (sp.EDGE, sp.EDGE), (sp.EDGE, sp.PLANE),
                              (sp.VERTEX, sp.PLANE), (sp.VERTEX, sp.EDGE),
                              (sp.VERTEX, sp.VERTEX)}


def test_the_boxs_symmetries_permute_its_features():
    """The identity, the half turn about z (+-x and +-y swap), and two turn-overs (top and
    base swap): as permutations of the features, and the orbits and canonical forms."""
    box = MODELS["box"]
    n = len(box.features)
    perms = box.permutations
    assert perms.shape == (4, n) and perms.dtype.kind == "i"
    np.testing.assert_array_equal(perms[0], np.arange(n))
    for perm in perms:
        np.testing.assert_array_equal(np.sort(perm), np.arange(n))
        for i, j in enumerate(perm):
            assert box.features[i].kind == box.features[j].kind
    name = [f.name for f in box.features]
    half = {name[i]: name[j] for i, j in enumerate(perms[1])}
    assert [half[f"face_{k}"] for k in range(6)] == [f"face_{k}" for k in (0, 1, 4, 5, 2, 3)]
    assert half["vertex_0"] == "vertex_2" and half["edge_0_1"] == "edge_2_3"
    np.testing.assert_array_equal(box.upright, [True, True, False, False])
    np.testing.assert_array_equal(box.orbits[:6], [0, 0, 2, 3, 2, 3])
    np.testing.assert_array_equal(box.upright_orbits[:6], [0, 1, 2, 3, 2, 3])
    np.testing.assert_array_equal(box.orbits, perms.min(axis=0))
    np.testing.assert_array_equal(box.upright_orbits, perms[:2].min(axis=0))
    # the half turn takes face_4 to face_2, a turn-over takes face_1 (the top) to face_0
    assert box.canonical((4, None, 1)) == (2, -1, 0)
    assert box.canonical((4, None, 1), upright=True) == (2, -1, 1)
    assert box.canonical((None,), upright=True) == (-1,)
    assert set(MODELS) == set(LIBRARY.names())
    lone = MODELS["l_block"]
    np.testing.assert_array_equal(lone.permutations, [np.arange(len(lone.features))])
    np.testing.assert_array_equal(lone.orbits, np.arange(len(lone.features)))


# --- the input: sensed features, the footprint, the query file --------------------------------

def test_a_sensed_feature_is_refused_with_its_exact_message():
    plane = "feature 3: covariance is singular in the components a plane binds: an exact " \
            "feature cannot be gated"
    for kwargs, message in [
        ({"kind": "cylinder"}, "feature 3: unknown kind 'cylinder' (known: plane, edge, vertex)"),
        ({"kind": 7}, "feature 3: unknown kind 7 (VERTEX=0, EDGE=1, PLANE=2)"),
        ({"kind": True}, "feature 3: unknown kind True (VERTEX=0, EDGE=1, PLANE=2)"),
        ({"cov": np.zeros((6, 6))}, plane),
        ({"cov": np.diag([1.0, 1.0, 0.0, 1.0, 1.0, 1.0])}, plane),
        ({"kind": "plane", "length": 0.1}, "feature 3: a plane has no length"),
        ({"kind": "vertex", "length": 0.1}, "feature 3: a vertex has no length"),
        ({"kind": "edge", "length": -0.1},
         "feature 3: length must be a finite number >= 0 m, got -0.1"),
        ({"kind": "edge", "length": float("inf")},
         "feature 3: length must be a finite number >= 0 m, got inf"),
        ({"support_points": [0, 0, 0, 1, 1, 1, 2]},
         "feature 3: support_points must be points of 3 coordinates, got 7 numbers"),
        ({"x": [1, 2, 3]}, "feature 3: location must have shape (6,), got (3,)"),
        ({"cov": np.ones(35)}, "feature 3: covariance must have shape (6, 6), got (35,)"),
    ]:
        args = {"kind": "plane", "x": GOOD_X, "cov": GOOD_COV, **kwargs}
        with pytest.raises(InputError) as error:
            sensed_feature(args.pop("kind"), args.pop("x"), args.pop("cov"), name="feature 3",
                           **args)
        assert str(error.value) == message


def test_a_sensed_feature_is_taken_as_given():
    assert KIND_BY_NAME == {"vertex": sp.VERTEX, "edge": sp.EDGE, "plane": sp.PLANE}
    f = sensed_feature("edge", list(GOOD_X), np.ravel(GOOD_COV).tolist(), length=0.1,
                       support_points=[0, 0, 0, 1, 2, 3], name="#2")
    assert (f.kind, f.length, f.id) == (sp.EDGE, 0.1, "#2") and isinstance(f.length, float)
    np.testing.assert_array_equal(f.x, GOOD_X)
    np.testing.assert_array_equal(f.cov, GOOD_COV)
    np.testing.assert_array_equal(f.support_points, [[0, 0, 0], [1, 2, 3]])
    # The components a kind leaves free may be exact (a vertex's orientation): accepted.
    vertex = sensed_feature(sp.VERTEX, GOOD_X, np.diag([1e-6] * 3 + [0.0] * 3))
    assert vertex.kind == sp.VERTEX and vertex.length == 0.0 and vertex.id == ""
    assert vertex.support_points.shape == (0, 3)
    bare = SensedFeature(sp.PLANE, GOOD_X, GOOD_COV)
    assert (bare.length, bare.id, bare.support_points.shape) == (0.0, "", (0, 3))
    assert (TABLE.height, TABLE.height_std, TABLE.tilt_std) == (0.20, 0.001, 0.005)


def test_a_footprint_is_checked_naming_it():
    fp = footprint(1, 2, 0.5, np.ravel(FOOTPRINT_COV).tolist())
    assert (fp.x, fp.y, fp.yaw) == (1.0, 2.0, 0.5) and isinstance(fp.x, float)
    np.testing.assert_array_equal(fp.cov, FOOTPRINT_COV)
    for args, name, message in [
        ((float("nan"), 0, 0, np.eye(3)), "prior", "prior: x is not finite: nan"),
        ((0, float("inf"), 0, np.eye(3)), "fp", "fp: y is not finite: inf"),
        ((0, 0, 0, -np.eye(3)), "prior",
         "prior: covariance is not positive semi-definite (smallest eigenvalue -1)"),
        ((0, 0, 0, np.zeros((3, 3))), "fp", "fp: covariance must be positive definite"),
        ((0, 0, 0, np.ones(4)), "prior", "prior: covariance must have shape (3, 3), got (4,)"),
    ]:
        with pytest.raises(InputError) as error:
            footprint(*args, name=name)
        assert str(error.value) == message
    with pytest.raises(InputError) as error:
        footprint(0, 0, float("nan"), np.eye(3))
    assert str(error.value) == "prior: yaw is not finite: nan"


def test_the_query_file_round_trips_every_field(tmp_path):
    edge = SensedFeature(sp.EDGE, GOOD_X, GOOD_COV * 2, 0.125, np.zeros((0, 3)))
    plane = SensedFeature(sp.PLANE, GOOD_X + 0.1, GOOD_COV, 0.0,
                          np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]))
    vertex = SensedFeature(sp.VERTEX, -GOOD_X, GOOD_COV * 3)
    fp = Footprint(0.62, -0.05, 0.35, FOOTPRINT_COV)
    text = query_text([edge, plane, vertex], fp)
    assert "length: 0.125" in text and text.count("length") == 1
    assert text.count("support_points") == 1 and "prior:" in text
    path = tmp_path / "q.yaml"
    path.write_text(text)
    features, prior = load_query(path)
    for got, want in zip(features, (edge, plane, vertex), strict=True):
        assert got.kind == want.kind and got.length == want.length
        np.testing.assert_array_equal(got.x, want.x)
        np.testing.assert_array_equal(got.cov, want.cov)
        np.testing.assert_array_equal(got.support_points, want.support_points)
    assert [f.id for f in features] == [f"{path}: features[{i}]" for i in range(3)]
    assert (prior.x, prior.y, prior.yaw) == (0.62, -0.05, 0.35)
    np.testing.assert_array_equal(prior.cov, FOOTPRINT_COV)
    path.write_text(query_text([vertex]))
    features, prior = load_query(path)
    assert prior is None and len(features) == 1 and features[0].length == 0.0
    assert "prior" not in query_text([vertex])
    path.write_text(query_text([]))
    assert load_query(path) == ([], None)
    path.write_text("")
    assert load_query(path) == ([], None)


def test_a_bad_query_file_is_refused_with_its_exact_message(tmp_path):
    eye = np.eye(6).ravel().tolist()
    path = tmp_path / "q.yaml"
    for text, message in [
        (f"features: [{{kind: edge, location: [0, 0, 0, 0, 0, 0], covariance: {eye}, "
         "length: 0.1}, {kind: plane, location: [0, 0, 0, 0, 0, 0], covariance: "
         f"{eye}, length: 0.1}}]", "features[1]: a plane has no length"),
        (f"features: [{{kind: plane, location: [0, 0, 0, 0, 0, 0], covariance: {eye}, "
         "support_points: [[0, 0, 0], [0, 0]]}]",
         "features[0].support_points[1]: expected a list of 3 numbers, got a list of 2"),
        ("prior: {x: 0, y: 0, yaw: 0, covariance: [0, 0, 0, 0, 0, 0, 0, 0, 0]}",
         "prior: covariance must be positive definite"),
        ("prior: {x: 0, y: 0, yaw: 0, covariance: [1, 0, 0, 0, 1, 0, 0, 0, 1], z: 1}",
         "prior: unknown field(s): z"),
        ("featurez: []", "(top level): unknown field(s): featurez"),
    ]:
        path.write_text(text)
        with pytest.raises(ConfigError) as error:
            load_query(path)
        assert str(error.value) == f"{path}: {message}"


def test_features_that_no_model_explains_leave_the_prior_hypotheses_as_clutter(rng):
    """Up to ``max_nulls`` sensed features that fit no model (spurious planes): every
    feature goes to the null branch and each model stays where the prior alone puts it,
    its score that of the prior alone plus the log clutter density of each feature; one
    feature more than ``max_nulls`` leaves nothing. (The footprint trusted: its null
    branch would put each model anywhere near it.)"""
    model = MODELS["box"]
    fp = footprint_of(model, BOX_POSE, rng)
    recognizer = Recognizer(MODELS, footprint_outlier=0.0)
    alone = {(h.model, round(h.x[5], 6)): h for h in recognizer.recognize([], fp, TABLE)
             .hypotheses}
    spurious = [syn.spurious_plane(rng, BOX_POSE[:3] + [0, 0, 0.5]) for _ in range(3)]
    for count in (1, 2):
        result = recognizer.recognize(spurious[:count], fp, TABLE)
        assert {(h.model, round(h.x[5], 6)) for h in result.hypotheses} == set(alone)
        clutter = count * np.log(clutter_density(sp.PLANE, recognizer.workspace))
        for h in result.hypotheses:
            assert h.pairings == (None,) * count
            assert h.score == pytest.approx(alone[h.model, round(h.x[5], 6)].score + clutter,
                                            abs=1e-9)
    assert recognizer.recognize(spurious, fp, TABLE).hypotheses == ()


def test_two_spurious_planes_among_true_faces_go_to_the_null_branch(rng):
    """Two nulls are allowed (max_nulls 2): with two spurious planes beside the box's
    top, the box is located by its top, both planes null."""
    top = syn.observe(MODELS["box"], "face_1", BOX_POSE, rng)
    planes = [syn.spurious_plane(rng, BOX_POSE[:3] + [0, 0, 0.5]) for _ in range(2)]
    best = RECOGNIZER.recognize([top, *planes], footprint_of(MODELS["box"], BOX_POSE, rng),
                                TABLE).best
    assert best.model in ("box", "chamfered_box") and best.pairings[1:] == (None, None)
    assert best.pairings[0] is not None


def test_the_size_evidence_is_the_gaussian_log_likelihood_of_the_size():
    """At the model's exact size and area the log likelihood is that of three Gaussians at
    their mean, -sum(log(sqrt(2 pi) std)); a size 3 std off in length costs 4.5 more; past
    the gate, None; a footprint without a size weighs 0."""
    box = MODELS["box"]
    size, area = box.model.footprint_size, box.model.footprint_area
    std = 0.005
    area_std = footprint_area_std(size, std)
    exact = Footprint(0.6, 0.0, 0.0, FOOTPRINT_COV, np.array(size), std, area)
    expected = -float(np.sum(np.log(np.sqrt(2 * np.pi) * np.array([std, std, area_std]))))
    assert size_evidence(box, exact) == pytest.approx(expected, rel=1e-12)
    off = Footprint(0.6, 0.0, 0.0, FOOTPRINT_COV, np.array(size) + [3 * std, 0], std, area)
    assert size_evidence(box, off) == pytest.approx(expected - 4.5, rel=1e-12)
    far = Footprint(0.6, 0.0, 0.0, FOOTPRINT_COV, np.array(size) + [10 * std, 0], std, area)
    assert size_evidence(box, far) is None
    assert size_evidence(box, Footprint(0.6, 0.0, 0.0, FOOTPRINT_COV)) == 0.0


def test_a_top_alone_keeps_a_model_without_the_half_turn_in_both_places():
    """The footprint gives the yaw modulo a half turn; the chamfered box's top alone does
    not say which way its chamfer points, so both places stay (equally likely), each the
    footprint's yaw or its half turn; the box, the same either way, is one answer, with
    the whole of its model's prior: as likely as the chamfered box's two together (the top
    fits both alike), not half as likely. Only the models a half turn maps onto
    themselves have it (RecognitionModel.half_turn)."""
    top = exact_feature("face_1", model="chamfered_box")
    result = RECOGNIZER.recognize([top], BOX_FOOTPRINT, TABLE, models=["chamfered_box",
                                                                       "box"])
    chamfered = [h for h in result.hypotheses if h.model == "chamfered_box"]
    assert len(chamfered) == 2
    yaws = sorted(np.degrees(h.x[5]) % 360.0 for h in chamfered)
    assert yaws[1] - yaws[0] == pytest.approx(180.0, abs=0.5)
    assert any(abs((np.degrees(h.x[5]) - np.degrees(BOX_POSE[5]) + 180) % 360 - 180) < 0.5
               for h in chamfered)
    assert chamfered[0].probability == pytest.approx(chamfered[1].probability, rel=0.05)
    boxes = [h for h in result.hypotheses if h.model == "box"]
    assert len(boxes) == 1
    assert boxes[0].probability == pytest.approx(sum(h.probability for h in chamfered),
                                                 rel=0.05)
    assert {n for n, m in MODELS.items() if m.half_turn} == {"block", "box", "tall_box"}


def test_a_chamfers_edge_pairs_where_a_crossing_finds_it():
    """Compiled with the sensing's jump threshold, the chamfered box's chamfer edge lies
    the crossing offset (5 mm) out across it: an edge sensed there pairs with it and the
    location is not pulled; compiled without, the same edge is 5 mm off its model edge and
    pulls the location out (the model's y) towards it."""
    jump = 0.005
    crossed = compile_library(LIBRARY, crossing_jump=jump)["chamfered_box"]
    plain = MODELS["chamfered_box"]
    name = next(e.name for e in plain.model.edges if {e.a, e.b} == {6, 7})
    moved = crossed.features[crossed.index[name]].x[:3] - plain.features[plain.index[name]].x[:3]
    np.testing.assert_allclose(moved, [0.0, jump, 0.0], atol=1e-12)    # out, the +y side
    edge = SensedFeature(sp.EDGE, sp.oplus(BOX_POSE, crossed.features[crossed.index[name]].x),
                         np.diag(syn.STD[sp.EDGE] ** 2))
    sensed = [exact_feature(f, model="chamfered_box") for f in ("face_1", "face_2", "face_3")]
    best = Recognizer({"chamfered_box": crossed}).recognize([*sensed, edge], BOX_FOOTPRINT,
                                                            TABLE).best
    assert best.pairings[3] == name
    e = sp.oplus(sp.ominus(best.x), BOX_POSE)
    assert float(e @ np.linalg.solve(best.cov, e)) < chi2.ppf(0.99, 6)
    assert float(np.abs(e).max()) < 1e-9 and best.mahalanobis2 < 1e-9
    pulled = Recognizer({"chamfered_box": plain}).recognize([*sensed, edge], BOX_FOOTPRINT,
                                                           TABLE).best
    assert pulled.pairings[3] == name and pulled.mahalanobis2 > chi2.ppf(0.99, 2)
    assert sp.oplus(sp.ominus(BOX_POSE), pulled.x)[1] > 0.001      # towards the edge sensed
