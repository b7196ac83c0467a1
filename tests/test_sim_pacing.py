"""The simulator's synchronous pacing (april_sim.pacing), on a clock the test turns."""

import numpy as np
import pytest

from april_sim.pacing import LATE_WAIT, SynchronousPacer

PERIOD = 0.01


class Clock:
    """Wall time that moves only when the test says."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock():
    return Clock()


def pacer(clock, start_timeout=5.0, sync_timeout=1.0):
    return SynchronousPacer(PERIOD, start_timeout, sync_timeout, clock=clock)


def test_the_first_step_waits_for_a_controller_and_a_listener(clock):
    p = pacer(clock)
    for controller, listening in ((False, False), (True, False), (False, True)):
        decision = p.ready(0, 0.0, controller, listening, -np.inf, -np.inf)
        assert not decision.ready and decision.throttled
        assert decision.log == ("info", "synchronous mode: waiting for a compliance "
                                        "controller (a publisher of the corrections)")
    assert p.ready(0, 0.0, True, True, -np.inf, -np.inf).ready


def test_the_first_step_goes_on_alone_after_the_start_timeout(clock):
    p = pacer(clock, start_timeout=5.0)
    clock.now += 4.999
    assert not p.ready(0, 0.0, False, False, -np.inf, -np.inf).ready
    clock.now += 0.001
    decision = p.ready(0, 0.0, False, False, -np.inf, -np.inf)
    assert decision.ready and not decision.throttled
    assert decision.log[0] == "info" and "no compliance controller after 5 s" in decision.log[1]


def test_each_step_waits_for_the_correction_of_the_step_before(clock):
    p = pacer(clock)
    t = 1.23
    assert not p.ready(123, t, True, False, t - PERIOD, -np.inf).ready
    assert p.ready(123, t, True, False, t, -np.inf) == p.ready(124, t, True, False, t, -np.inf)
    assert p.ready(123, t, True, False, t - 1e-10, -np.inf).ready     # within the slack
    assert not p.ready(123, t, True, False, t - 1e-8, -np.inf).ready
    assert p.ready(123, t, False, False, -np.inf, -np.inf).ready       # no controller


def test_a_missing_correction_is_waited_for_sync_timeout_then_stepped_over(clock):
    p = pacer(clock, sync_timeout=1.0)
    t = 2.0
    assert not p.ready(200, t, True, False, t - PERIOD, -np.inf).ready
    clock.now += 0.999
    assert not p.ready(200, t, True, False, t - PERIOD, -np.inf).ready
    clock.now += 0.001
    decision = p.ready(200, t, True, False, t - PERIOD, -np.inf)
    assert decision.ready and decision.throttled and p.misses == 1
    assert decision.log == ("warning", "no correction for t = 2.000 s within 1 s; stepping on "
                                       "(1 missed)")
    # Late: the next step waits LATE_WAIT only for its correction, then steps over it.
    assert not p.ready(201, t + PERIOD, True, False, t, -np.inf).ready
    clock.now += LATE_WAIT * 0.99
    assert not p.ready(201, t + PERIOD, True, False, t, -np.inf).ready
    clock.now += LATE_WAIT * 0.02
    assert p.ready(201, t + PERIOD, True, False, t, -np.inf).ready and p.misses == 2
    # A correction in step again: the wait is sync_timeout again.
    t2 = t + 2 * PERIOD
    assert p.ready(202, t2, True, False, t2, -np.inf).ready and p.misses == 2
    assert not p.ready(203, t2 + PERIOD, True, False, t2, -np.inf).ready
    clock.now += 0.5
    assert not p.ready(203, t2 + PERIOD, True, False, t2, -np.inf).ready
    assert p.ready(203, t2 + PERIOD, True, False, t2 + PERIOD, -np.inf).ready
    assert p.misses == 2


def test_the_nominal_twist_is_waited_for_while_its_source_keeps_step(clock):
    p = pacer(clock)
    t = 3.0
    in_step = t - PERIOD                     # it answered the step before
    assert not p.ready(300, t, True, False, t, in_step).ready
    assert p.ready(300, t, True, False, t, t).ready
    assert p.ready(300, t, True, False, t, 0.0).ready                  # unstamped: not in step
    assert p.ready(300, t, True, False, t, t - 2 * PERIOD).ready       # fell behind: not waited
    clock.now += 1.0
    assert not p.ready(300, t, True, False, t, in_step).ready          # the wait starts now
    clock.now += 1.0
    decision = p.ready(300, t, True, False, t, in_step)
    assert decision.ready and "no nominal twist for t = 3.000 s" in decision.log[1]
