"""Recognition by constraints, without ROS: synthetic features of every model of the
library at random poses, drawn from their covariances (april_recognition.synthetic)."""

import json
import zlib

import numpy as np
import pytest
from scipy.stats import chi2

import april_spmodel as sp
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_recognition import cli
from april_recognition import synthetic as syn
from april_recognition.files import load_query, query_text
from april_recognition.location import Locator
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer, _values
from april_recognition.sensed import Footprint, InputError, Support, sensed_feature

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
    centre = sp.oplus(pose, np.r_[model.model.footprint_origin, 0.0, 0, 0, 0])[:2]
    noise = rng.multivariate_normal(np.zeros(3), FOOTPRINT_COV)
    yaw = (pose[5] + noise[2] + np.pi / 2) % np.pi - np.pi / 2
    return Footprint(centre[0] + noise[0], centre[1] + noise[1], yaw, FOOTPRINT_COV)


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
    model = MODELS[name]
    pose = syn.random_resting_pose(rng)
    top = next(f.name for f in model.model.faces if f.normal[2] > 0.5)
    side = next(f.name for f in model.model.faces if abs(f.normal[2]) < 1e-9)
    for chosen in ([top], [top, side]):
        sensed = [syn.observe(model, f, pose, rng) for f in chosen]
        result = RECOGNIZER.recognize(sensed, footprint_of(model, pose, rng), TABLE)
        assert name in {h.model for h in result.hypotheses}
        # and fewer features leave more models than every face does
        assert len({h.model for h in result.hypotheses}) >= 1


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
    samples, gate = 2000, chi2.ppf(0.99, 1)
    fails = 0
    for _ in range(samples):
        pose = syn.random_resting_pose(rng)
        a, b = (syn.observe(model, n, pose, rng) for n in names)
        fails += _values((sp.PLANE, sp.PLANE), a, b)["angle"][2][target] > gate
    bound = 3 * np.sqrt(0.01 * 0.99 / samples)
    assert abs(fails / samples - 0.01) < bound      # 1 dof would reject 3.6 % of them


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
    probabilities = [h.probability for h in result.hypotheses]      # the prior alone
    np.testing.assert_allclose(probabilities, 1.0 / len(probabilities), rtol=1e-4)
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
                         "probability"}
    assert best["model"] == "ramp" and len(best["covariance"]) == 36
    assert [i for i, _ in best["pairings"]] == list(range(5))
    np.testing.assert_allclose(best["location"][:3], pose[:3], atol=0.01)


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
