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
    a metre away, which predicts no face there, every goal misses: 1."""
    box = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0)
    far = replace(box, x=sp.oplus(POSE, [0.5, 0, 0, 0, 0, 0]))
    goal = top_goal(box)
    assert ev.chances(MODELS, [box, far], [goal], LIMITS, spot=True)[:, 0] == \
        pytest.approx([1.0])
    for k in range(4):
        evidence = ev.Evidence()
        for _ in range(k):
            evidence.missed(goal)
        for _ in range(3 - k):
            evidence.found.append(goal)
        tail = ev.misses_tail(MODELS, [box, far], evidence, LIMITS, MISS)
        assert tail == pytest.approx([binom.sf(k - 1, 3, MISS), 1.0], rel=1e-9)
    assert ev.misses_tail(MODELS, [box], ev.Evidence(), LIMITS, MISS) == pytest.approx([1])


def runner_with(tail, footprint=None, left_out=False, budget=6):
    """A runner with one precise box hypothesis left, probability 1, its misses' tail
    ``tail`` (set by hand), two goals missed of three."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, footprint, TABLE, budget=budget)
    hyp = Hypothesis("box", POSE, np.eye(6) * 1e-8, (), 0.0, footprint_left_out=left_out)
    runner.hypotheses, runner.probabilities = (hyp,), np.array([1.0])
    goal = top_goal(hyp)
    runner.evidence.missed(goal)
    runner.evidence.missed(goal)
    runner.evidence.found.append(goal)
    runner.tails = np.array([tail])
    runner.candidates = list                                   # nothing left to sense
    return runner


FOOTPRINT = Footprint(POSE[0], POSE[1], POSE[5], np.diag([0.005**2, 0.005**2, 0.03**2]))


def test_a_contradicted_hypothesis_is_no_answer_and_the_end_says_why():
    """At the gates' level (1 - gate, 0.01) a hypothesis is not contradicted and is
    recognized; just under it, it is not an answer: with nothing left to sense the end is
    'no sensable feature discriminates', naming the likeliest, the goals that missed of
    those that ran, and the tail; where the vision's footprint placed it, that the
    footprint disagrees with the goals."""
    level = 1.0 - RECOGNIZER.gate
    assert not runner_with(level).contradicted
    assert runner_with(level).decide().recognized
    finish = runner_with(level * 0.99).decide()
    assert not finish.recognized and finish.stuck
    assert finish.message.startswith(f"{wording.NOTHING_DISCRIMINATES}: 1 hypotheses left")
    said = ("; the goals contradict the likeliest, box: 2 of 3 missed, so many with "
            "probability 9.9e-03 under it")
    assert finish.message.endswith(said)                        # no footprint: not blamed
    trusted = runner_with(level * 0.99, FOOTPRINT).decide().message
    assert trusted.endswith(said + f" ({wording.FOOTPRINT_CONTRADICTED}, or the object is "
                                   "none of the models)")
    left_out = runner_with(level * 0.99, FOOTPRINT, left_out=True).decide().message
    assert left_out.endswith(said)


def test_the_budget_spent_on_a_contradicted_hypothesis_is_no_answer_either():
    """The budget spent: a hypothesis the goals contradict is not recognized (one that
    they do not, with the same budget, is)."""
    assert runner_with(0.5, budget=0).decide().recognized
    finish = runner_with(0.001, FOOTPRINT, budget=0).decide()
    assert not finish.recognized and not finish.stuck
    assert finish.message.startswith(f"{wording.BUDGET_SPENT} (0 goals): 1 hypotheses")
    assert wording.FOOTPRINT_CONTRADICTED in finish.message


def test_the_belief_keeps_the_tail_of_each_of_its_hypotheses():
    """After goals at the box's top that found nothing, the runner's tails are the misses'
    tails of its belief's hypotheses, and the box, whose top the goals aimed at, is
    contradicted while it is the likeliest."""
    runner = ac.ActiveRecognition(RECOGNIZER, SENSABLE, FOOTPRINT, TABLE)
    box = next(h for h in runner.hypotheses if h.model == "box")
    for _ in range(3):
        runner.missed(top_goal(box))
    assert runner.tails == pytest.approx(ev.misses_tail(
        MODELS, runner.hypotheses, runner.evidence, LIMITS, runner.miss_rate))
    mine = [t for h, t in zip(runner.hypotheses, runner.tails, strict=True)
            if h.model == "box"]
    assert mine and max(mine) < 1.0 - RECOGNIZER.gate
    assert runner.contradicted == (runner.tails[0] < 1.0 - RECOGNIZER.gate)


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
