"""What a goal finds is the feature it hypothesized only within the sensing's gate: the
chance model (april_recognition.predictions) applies april_sensing.runner's test of the
hypothesis to the finds, so a goal aimed at a box's edge does not find a taller box's
edge 3 cm higher as hypothesized; it senses it all the same, refused, so that misses and
the choice are not gated; the oracle refuses as the sensing server does."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import april_spmodel as sp
from april_description.cell import load_cell
from april_description.models import load_models
from april_recognition import choice as ch
from april_recognition import evidence as ev
from april_recognition import predictions as pd
from april_recognition import sensable as sn
from april_recognition import synthetic as syn
from april_recognition.models import compile_library
from april_recognition.recognizer import Hypothesis
from april_sensing.observations import NOT_FOUND
from april_sensing.planning import FUSION_GATE, Settings
from april_sensing.runner import FusionError, Sequencer

MODELS = compile_library(load_models())
LIMITS = sn.SensingLimits.from_settings(Settings.from_cell(load_cell()))
SENSABLE = sn.Sensable(MODELS, LIMITS)
POSE = np.array([0.62, -0.05, 0.20, 0.0, 0.0, 0.35])
#: About the vision's footprint: 5 mm across the table, 1 mm in height, 2 deg of yaw.
COV = np.diag([0.005, 0.005, 0.001, 0.002, 0.002, 0.035]) ** 2
MISS = 0.05


def target(model: str, feature: str):
    return next(t for t in SENSABLE.targets[model] if t.feature == feature)


def goal_of(h, feature: str):
    return ch.candidate(h, target(h.model, feature), 0.0, "")


def runner_refuses(kind: int, goal_x, goal_cov, sensed_x, sensed_cov) -> bool:
    """Whether april_sensing.runner's own test of the hypothesis refuses ``sensed_x``."""
    check = SimpleNamespace(goal=SimpleNamespace(kind=kind, hypothesis=goal_x,
                                                 hypothesis_cov=goal_cov), motions=[])
    try:
        Sequencer._check_hypothesis(check, SimpleNamespace(x=sensed_x, cov=sensed_cov), ())
    except FusionError as error:
        assert error.cause == NOT_FOUND
        return True
    return False


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([sp.PLANE, sp.EDGE]),
       st.lists(st.floats(-0.02, 0.02), min_size=3, max_size=3),
       st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3),
       st.floats(0.3, 3.0))
def test_the_gate_distances_are_the_sensing_runners_own_test(kind, shift, turn, scale):
    """``gate_distances`` over ``gate_limit`` exactly where april_sensing.runner refuses
    the feature as not the one hypothesized (the same gate), and the distance the one
    the runner's test defines."""
    goal_x = sp.oplus(POSE, [0.05, 0.02, 0.06, 0.0, 0.0, 0.0])
    goal_cov = COV * scale
    sensed = sp.oplus(goal_x, [*shift, *turn])
    d2 = pd.gate_distances(kind, goal_x[None], goal_cov[None], sensed[None])
    refused = runner_refuses(kind, goal_x, goal_cov, sensed, np.diag(syn.STD[kind] ** 2))
    assert refused == (d2[0] > pd.gate_limit(kind))
    # The distance itself, from its definition: the bound error, in the sensed feature's
    # frame, against the goal's covariance carried there and the sensing noise.
    b = sp.binding_matrix(kind)
    j = sp.differential_jacobian(sp.oplus(sp.ominus(goal_x), sensed))
    s = b @ j @ goal_cov @ j.T @ b.T + pd.noise(kind)
    error = sp.bound_error(kind, sensed, goal_x)
    assert d2[0] == pytest.approx(float(error @ np.linalg.solve(s, error)), rel=1e-9)


def test_a_goal_without_a_covariance_where_it_binds_is_not_gated():
    """As the runner skips a goal whose covariance is singular in the bound components,
    so does the chance model (distance 0, chance 1), however far the feature."""
    goal_x = sp.oplus(POSE, [0.05, 0.02, 0.06, 0.0, 0.0, 0.0])
    far = sp.oplus(goal_x, [0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    zero = np.zeros((1, 6, 6))
    assert pd.gate_distances(sp.PLANE, goal_x[None], zero, far[None]).tolist() == [0.0]
    assert pd.gate_chances(sp.PLANE, goal_x[None], zero, far[None]) == pytest.approx([1.0])
    assert not runner_refuses(sp.PLANE, goal_x, zero[0], far, np.diag(syn.STD[sp.PLANE]**2))
    assert pd.gate_chances(sp.PLANE, goal_x[None], COV[None], far[None])[0] < 1e-6


def test_the_gate_chance_is_the_share_of_sensed_features_the_runner_takes():
    """A plane predicted ``offset`` above its goal: the chance it passes is the share of
    features sensed there (its place drawn from the goal's covariance, the sensing's noise
    on it) that the runner's test takes, relative to the FUSION_GATE it takes at the
    goal's own place, within four standard errors of 2,000 draws; from 1 at the goal's
    place down to none 2 cm off."""
    rng = np.random.default_rng(11)
    goal_x = sp.oplus(POSE, [0.05, 0.02, 0.06, 0.0, 0.0, 0.0])
    n = 2000
    std = syn.STD[sp.PLANE] * np.isin(np.arange(6), sp.BOUND_COMPONENTS[sp.PLANE])
    seen = []
    for offset in (0.0, 0.003, 0.004, 0.02):
        predicted = sp.oplus(goal_x, [0.0, 0.0, offset, 0.0, 0.0, 0.0])
        q = pd.gate_chances(sp.PLANE, goal_x[None], COV[None], predicted[None])[0]
        place = sp.oplus(sp.oplus(goal_x, rng.multivariate_normal(np.zeros(6), COV, n)),
                         np.array([0.0, 0.0, offset, 0.0, 0.0, 0.0]))
        sensed = sp.oplus(place, rng.normal(size=(n, 6)) * std)
        d2 = pd.gate_distances(sp.PLANE, np.repeat(goal_x[None], n, 0),
                                  np.repeat(COV[None], n, 0), sensed)
        share = float(np.mean(d2 <= pd.gate_limit(sp.PLANE)))
        passes = q * FUSION_GATE                     # the chance is relative to the goal's
        assert abs(share - passes) <= 4.0 * np.sqrt(max(passes * (1 - passes), 1 / n) / n)
        seen.append(q)
    assert seen[0] == pytest.approx(1.0, abs=1e-9)
    assert seen[0] > seen[1] > seen[2] > 0.05 and seen[3] < 1e-6


def test_a_box_edge_goal_finds_its_own_edge_but_not_a_taller_box_edge_above_it():
    """Under the box, the goal aimed at its top edge finds it (the gate takes its own
    place: the beams' chance); under the tall box at the same place, whose edge is 3 cm
    higher, the edge is met (the chance without the gate is the box's) but refused:
    nothing found."""
    box, tall = (Hypothesis(m, POSE, COV, (), 0.0) for m in ("box", "tall_box"))
    goal = goal_of(box, "edge_4_5")
    args = (sp.EDGE, goal.x, goal.length, LIMITS, goal.span, goal.inset)
    ungated = pd.found_chance(MODELS["box"], box, *args)
    assert ungated > 0.99
    assert pd.found_chance(MODELS["box"], box, *args, goal.cov) == pytest.approx(
        ungated, rel=1e-9)
    assert pd.found_chance(MODELS["tall_box"], tall, *args) > 0.99
    assert pd.found_chance(MODELS["tall_box"], tall, *args, goal.cov) < 1e-6
    assert pd.found_by(MODELS["tall_box"], tall, *args, goal.cov) is None
    # The goal's covariance gates, not the hypothesis's: a tall box known to 5 cm, whose
    # own covariance would take its edge 3 cm off, is refused by the box's goal the same.
    loose = Hypothesis("tall_box", POSE, np.diag([0.05, 0.05, 0.05, 0.002, 0.002, 0.035])**2,
                       (), 0.0)
    assert pd.found_chance(MODELS["tall_box"], loose, *args) > 0.3
    assert pd.found_chance(MODELS["tall_box"], loose, *args, goal.cov) < 1e-6


def test_a_find_is_weighed_as_hypothesized_a_miss_and_the_choice_are_not():
    """The box's top edge goal found its edge: under the tall box, whose edge there lies
    off the goal's gate, the find is one the goal would not have made (FOUND_ANYWAY); had
    it missed, the tall box, whose edge the goal would have sensed all the same (refused,
    returned, taken as sensed elsewhere), explains the miss no better than the box (its
    miss rate). The chooser predicts the tall box's edge sensed there."""
    box, tall = (Hypothesis(m, POSE, COV, (), 0.0) for m in ("box", "tall_box"))
    goal = goal_of(box, "edge_4_5")
    found = ev.Evidence()
    found.found.append(goal)
    likelihoods = ev.outcome_likelihoods(MODELS, [box, tall], found, LIMITS, MISS)
    assert likelihoods[0] > 0.9 and likelihoods[1] == pytest.approx(ev.FOUND_ANYWAY)
    missed = ev.Evidence()
    missed.missed(goal)
    likelihoods = ev.outcome_likelihoods(MODELS, [box, tall], missed, LIMITS, MISS)
    assert likelihoods == pytest.approx([MISS, MISS], rel=0.05)
    (_, seen, chances), = ch.predictions(SENSABLE, (box, tall), [0, 1],
                                         [(0, target("box", "edge_4_5"))])
    assert seen[1] is not None and seen[1][0][2] - seen[0][0][2] == pytest.approx(0.03)
    assert chances[1] > 0.99


def test_the_oracle_refuses_a_feature_outside_the_goals_gate_and_returns_it():
    """The oracle answers as the sensing server does: the tall box's edge, met by a goal
    at the box's, ends NOT_FOUND with the edge sensed (which the evidence takes, square
    to the goal, as sensed elsewhere); the box's own edge is sensed."""
    box = Hypothesis("box", POSE, COV, (), 0.0)
    goal = goal_of(box, "edge_4_5")
    request = SimpleNamespace(candidate=goal)
    rng = np.random.default_rng(3)
    on_tall = syn.SensingOracle(MODELS["tall_box"], POSE, LIMITS, rng)(request)
    assert on_tall.cause == NOT_FOUND and on_tall.feature is not None
    assert on_tall.feature.x[2] - goal.x[2] == pytest.approx(0.03, abs=0.005)
    evidence = ev.Evidence()
    assert evidence.goal_ended(goal, on_tall.cause, (), on_tall.feature) == ev.MISSED
    assert evidence.features == [on_tall.feature] and not evidence.misses
    on_box = syn.SensingOracle(MODELS["box"], POSE, LIMITS, rng)(request)
    assert on_box.cause == "" and on_box.feature is not None
    # A goal given without a covariance is not tested: the tall box's edge is sensed.
    untested = SimpleNamespace(candidate=replace(goal, cov=np.zeros((6, 6))))
    on_tall = syn.SensingOracle(MODELS["tall_box"], POSE, LIMITS, rng)(untested)
    assert on_tall.cause == "" and on_tall.feature.x[2] - goal.x[2] > 0.025
