"""An answer the goals contradict: the misses' tail under a hypothesis (a Poisson
binomial), and a recognition that does not answer with a hypothesis whose predicted
features the goals did not find, saying so."""

import itertools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binom

import april_spmodel as sp
from april_description.cell import load_cell
from april_description.models import load_models
from april_recognition import active as ac
from april_recognition import choice as ch
from april_recognition import evidence as ev
from april_recognition import sensable as sn
from april_recognition import wording
from april_recognition.models import compile_library
from april_recognition.recognizer import Hypothesis, Recognizer
from april_recognition.sensed import Footprint, Support
from april_sensing.planning import Settings

MODELS = compile_library(load_models())
RECOGNIZER = Recognizer(MODELS)
LIMITS = sn.SensingLimits.from_settings(Settings.from_cell(load_cell()))
SENSABLE = sn.Sensable(MODELS, LIMITS)
TABLE = Support(0.20)
POSE = np.array([0.62, -0.05, 0.20, 0.0, 0.0, 0.35])
MISS = 0.05


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=0, max_size=7), st.integers(0, 8))
def test_at_least_is_the_sum_over_every_outcome_with_that_many_events(p, count):
    """``at_least`` against the enumeration of the 2**m outcomes of m events."""
    exact = sum(np.prod([q if e else 1.0 - q for q, e in zip(p, events, strict=True)])
                for events in itertools.product((0, 1), repeat=len(p))
                if sum(events) >= count)
    got = ev.at_least(np.array(p, dtype=float).reshape(len(p), 1), count)
    assert got.shape == (1,)
    assert got[0] == pytest.approx(exact, abs=1e-12)


def top_goal(hyp):
    """A plane goal at the box top's first target, aimed from ``hyp``."""
    top = next(t for t in SENSABLE.targets["box"] if t.feature == "face_1")
    return ch.candidate(hyp, top, 0.0, "")


def test_the_misses_tail_is_binomial_for_a_sure_face_and_one_where_none_is_predicted():
    """Three goals at the box's top, under its beams for sure: after k of them miss, the
    tail under the box is the binomial's, P(K >= k) with the miss rate; under a box half
    a metre away, which predicts no face there, each goal misses unless it finds a face
    anyway (FOUND_ANYWAY)."""
    box = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0)
    far = replace(box, x=sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0]))
    goal = top_goal(box)
    assert ev.chances(MODELS, [box, far], [goal], LIMITS)[0] == pytest.approx([1.0, 0.0])
    for k in range(4):
        evidence = ev.Evidence()
        for _ in range(k):
            evidence.missed(goal)
        for _ in range(3 - k):
            evidence.found.append(goal)
        tail = ev.misses_tail(MODELS, [box, far], evidence, LIMITS, MISS)
        assert tail == pytest.approx([binom.sf(k - 1, 3, MISS),
                                      binom.sf(k - 1, 3, 1.0 - ev.FOUND_ANYWAY)], rel=1e-9)
    assert ev.misses_tail(MODELS, [box], ev.Evidence(), LIMITS, MISS) == pytest.approx([1])


def test_a_goal_counts_by_its_beams_whole_circle_and_a_find_where_none_was_predicted():
    """A box whose top ends 1 cm past the goal's spot: its spot is on the face, the beams'
    circle is not, and a miss there is what the box predicts (1 - FOUND_ANYWAY), as the
    belief weighs misses, not a 5 % event. A goal found where the box predicts nothing
    (FOUND_ANYWAY) beside one missed on its face: at least one miss has probability
    1 - (1 - 0.05) FOUND_ANYWAY under it."""
    box = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0)
    goal = top_goal(box)
    spot = sp.oplus(sp.ominus(POSE), goal.x)[:2]                       # the box's frame
    shift = 0.06 - 0.01 - spot[1]
    edge = replace(box, x=sp.oplus(POSE, [0, -shift, 0, 0, 0, 0]))
    assert ev.chances(MODELS, [edge], [goal], LIMITS, spot=True)[0, 0] == pytest.approx(1)
    assert ev.chances(MODELS, [edge], [goal], LIMITS)[0, 0] == pytest.approx(0.0)
    evidence = ev.Evidence()
    evidence.missed(goal)
    assert ev.misses_tail(MODELS, [edge], evidence, LIMITS, MISS) == pytest.approx(
        [1.0 - ev.FOUND_ANYWAY])
    elsewhere = top_goal(replace(box, x=sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0])))
    evidence.found.append(elsewhere)
    assert ev.misses_tail(MODELS, [box], evidence, LIMITS, MISS) == pytest.approx(
        [1.0 - (1.0 - MISS) * ev.FOUND_ANYWAY])


def runner_with(tail, footprint=None, left_out=False, budget=6, model_tail=None):
    """A runner with one precise box hypothesis left, probability 1, two goals missed of
    three, the misses' tail under it ``tail`` (and under its model ``model_tail``, the
    same if None) set by hand."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, footprint, TABLE, budget=budget)
    hyp = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0, footprint_left_out=left_out)
    runner.hypotheses, runner.probabilities = (hyp,), np.array([1.0])
    goal = top_goal(hyp)
    runner.evidence.missed(goal)
    runner.evidence.missed(goal)
    runner.evidence.found.append(goal)
    runner.tail = lambda model=False: tail if not model or model_tail is None else model_tail
    runner.candidates = list                                   # nothing left to sense
    return runner


FOOTPRINT = Footprint(POSE[0], POSE[1], POSE[5], np.diag([0.005**2, 0.005**2, 0.03**2]))


def test_a_contradicted_hypothesis_is_no_answer_and_the_end_says_why():
    """At the gates' level (1 - gate, 0.01) a hypothesis is not contradicted and is
    recognized; just under it, it is not an answer: with nothing left to sense the end is
    'contradicted', naming the likeliest, the goals that missed of those that ran, and
    the tail; where the vision's footprint placed it, that the footprint disagrees with
    the goals."""
    level = 1.0 - RECOGNIZER.gate
    assert not runner_with(level).contradicted()
    assert runner_with(level).decide().recognized
    finish = runner_with(level * 0.99).decide()
    assert not finish.recognized and finish.stuck
    assert finish.message.startswith(f"{wording.CONTRADICTED}: 1 hypotheses left (box 1.00)")
    said = ("; the goals contradict the likeliest, box: 2 of the 3 goals on its object "
            "missed, so many with probability 9.9e-03 under it")
    assert finish.message.endswith(said)                        # no footprint: not blamed
    trusted = runner_with(level * 0.99, FOOTPRINT).decide().message
    assert trusted.endswith(said + f" ({wording.FOOTPRINT_CONTRADICTED}, or the object is "
                                   "none of the models)")
    left_out = runner_with(level * 0.99, FOOTPRINT, left_out=True).decide().message
    assert left_out.endswith(said)


def test_a_model_the_goals_contradict_over_its_places_is_no_answer_either():
    """The box in two places (0.6 and 0.4) that nothing tells apart, the likeliest not
    contradicted: the model over its places is the answer, unless the goals contradict
    the model (its places' tails weighed), when the end is 'contradicted' with its tail."""
    level = 1.0 - RECOGNIZER.gate

    def two_places(model_tail):
        runner = runner_with(0.5, model_tail=model_tail)
        hyp, = runner.hypotheses
        turned = replace(hyp, x=sp.oplus(POSE, [0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2]))
        runner.hypotheses, runner.probabilities = (hyp, turned), np.array([0.6, 0.4])
        return runner.decide()

    finish = two_places(0.5)
    assert finish.recognized and finish.message.startswith(
        "recognized: box, probability 1.000 over 2 places")
    finish = two_places(level / 2)
    assert not finish.recognized and finish.message.startswith(wording.CONTRADICTED)
    assert finish.message.endswith("so many with probability 5.0e-03 under it")


def test_the_budget_spent_on_a_contradicted_hypothesis_is_no_answer_either():
    """The budget spent: a hypothesis the goals contradict is not recognized (one that
    they do not, with the same budget, is)."""
    assert runner_with(0.5, budget=0).decide().recognized
    finish = runner_with(0.001, FOOTPRINT, budget=0).decide()
    assert not finish.recognized and not finish.stuck
    assert finish.message.startswith(f"{wording.BUDGET_SPENT} (0 goals): 1 hypotheses")
    assert wording.FOOTPRINT_CONTRADICTED in finish.message


def test_the_goals_contradict_the_best_not_the_others_and_its_model_by_its_places():
    """Three goals missed at the box's top: a box there is contradicted and a box half a
    metre away (no face there) is not. The tail is the best's, whichever is best; over
    the model, the places' tails weighed by their probabilities; and a best that is
    contradicted is not recognized."""
    box = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0)
    far = replace(box, x=sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0]))
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE)
    for _ in range(3):
        runner.evidence.missed(top_goal(box))
    runner.candidates = list
    under_box = MISS**3
    runner.hypotheses, runner.probabilities = (box, far), np.array([0.995, 0.005])
    assert runner.tail() == pytest.approx(under_box, rel=1e-9) and runner.contradicted()
    under_far = (1.0 - ev.FOUND_ANYWAY) ** 3
    assert runner.tail(model=True) == pytest.approx(0.995 * under_box + 0.005 * under_far,
                                                    rel=1e-9)
    assert not runner.decide().recognized
    runner.hypotheses = (far, box)
    assert runner.tail() == pytest.approx(under_far) and not runner.contradicted()
    assert runner.decide().recognized
    runner.hypotheses = ()
    assert runner.tail() == 1.0 and runner.tail(model=True) == 1.0


def test_an_answer_reports_the_covariance_its_precision_is_judged_by():
    """A place whose features leave y and yaw free: judged from all (the footprint
    trusted) it reports its own covariance; from the features, or with the footprint
    doubted, the features' (which the message's precision quotes), in the result's
    messages too; its location is the same."""
    from april_recognition.conversions import hypothesis_msgs

    fused = np.eye(6) * 1e-8
    loose = np.diag([1e-8, 0.5**2, 1e-8, 1e-8, 1e-8, 0.3**2])
    hyp = Hypothesis("box", POSE, fused, (), 0.0, sensed_cov=loose)
    for precision_from, doubt, cov in (("all", 0.0, fused), ("features", 0.0, loose),
                                       ("all", 0.7, loose)):
        runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, None, TABLE,
                                      precision_from=precision_from)
        runner.hypotheses, runner.probabilities = (hyp,), np.array([1.0])
        runner.footprint_doubt = doubt
        assert np.array_equal(runner.answer.cov, cov)
        assert np.array_equal(runner.answer.x, POSE)
        msg, = hypothesis_msgs(runner)
        assert np.reshape(msg.spmodel_covariance, (6, 6)) == pytest.approx(cov)
    runner.hypotheses = ()
    assert runner.answer is None


def test_a_scene_ranks_a_contradicted_objects_goal_with_those_that_tell_places_apart():
    """The scene's information choice sends the goals that tell hypotheses apart before
    those that locate an object's one place left. An object whose one place the goals
    contradict has no place left: its goal (gain 1) goes before a locating one (gain 5);
    not contradicted, both locate, and the larger gain goes first."""
    from types import SimpleNamespace

    from april_recognition import scene as scn

    def proposal(gain, contradicted):
        recognition = SimpleNamespace(probabilities=np.array([0.995]), confidence=0.99,
                                      contradicted=lambda model=False: contradicted)
        decision = ac.Sense(SimpleNamespace(gain=gain, kind=sp.PLANE))
        return SimpleNamespace(recognition=recognition), decision

    chooser = SimpleNamespace(choice="information", cost="goals")
    locating, doubtful = proposal(5.0, False), proposal(1.0, True)
    assert scn.SceneRecognition._choose(chooser, [locating, doubtful]) is doubtful
    other = proposal(1.0, False)
    assert scn.SceneRecognition._choose(chooser, [locating, other]) is locating
