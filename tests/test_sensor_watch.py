"""The sensors' judge (april_sensing.sensor_watch): a stuck sensor and a NaN sensor told
from their readings, a healthy one never; and a sensing goal that meets one ends naming it,
which recognition takes as a fault of the cell."""

import math

import numpy as np
import pytest
from test_sensing_core import SETTINGS, START_JOINTS, narrow_goal, observation

import april_spmodel as sp
from april_description import puma560
from april_recognition.evidence import FATAL, failure_kind
from april_sensing import health
from april_sensing import observations as ob
from april_sensing import sensor_watch as sw
from april_sensing.runner import Sequencer
from april_sensing.sensor_watch import NAN_SPAN, NAN_TIME, STUCK_SAMPLES, SensorWatch

DT = 0.01                                          # the driver's period (s)
STILL = np.zeros(3)


def noisy(rng, n):
    """n readings of a healthy sensor at 5 cm: 1 mm of noise."""
    return [ob.Reading(0.05 + float(rng.normal(0.0, 1e-3)), 1e-6) for _ in range(n)]


def test_a_reading_repeated_bit_for_bit_stuck_samples_in_a_row_is_a_stuck_sensor():
    watch = SensorWatch()
    stuck = ob.Reading(0.0734, 1e-6)
    for k in range(STUCK_SAMPLES - 1):
        assert watch.update(k * DT, STILL, {"lf": stuck, "rf": ob.Reading(0.05 + k, 1e-6)}) == ""
    why = watch.update(STUCK_SAMPLES * DT, STILL, {"lf": stuck, "rf": ob.Reading(0.0, 1e-6)})
    assert why.startswith("lf is stuck: it read 0.0734 m") and f"{STUCK_SAMPLES} samples" in why
    assert set(watch.failed) == {"lf"}
    # Judged once, it stays failed whatever it reads next (until reset).
    assert watch.update(1.0, STILL, {"lf": ob.Reading(0.06, 1e-6)}) == why
    watch.reset()
    assert watch.update(2.0, STILL, {"lf": ob.Reading(0.06, 1e-6)}) == "" and not watch.failed


def test_a_repeat_broken_by_one_other_reading_starts_the_count_again():
    watch = SensorWatch()
    stuck, other = ob.Reading(0.0734, 1e-6), ob.Reading(0.0735, 1e-6)
    readings = [stuck] * (STUCK_SAMPLES - 1) + [other] + [stuck] * (STUCK_SAMPLES - 1)
    for k, r in enumerate(readings):
        assert watch.update(k * DT, STILL, {"lf": r}) == ""
    assert watch.update(len(readings) * DT, STILL, {"lf": stuck}) != ""


def test_readings_that_cannot_repeat_by_noise_are_not_judged_stuck():
    """No noise declared (variance 0), no return (+inf), too close (-inf): a repeat is what
    the sensor reads, not a fault; the same sample seen twice (one stamp) is one sample."""
    watch = SensorWatch()
    for k in range(10 * STUCK_SAMPLES):
        ranges = {"a": ob.Reading(0.05, 0.0), "b": ob.Reading(math.inf, 0.0),
                  "c": ob.Reading(-math.inf, 0.0)}
        assert watch.update(k * DT, STILL, ranges) == ""
    same = ob.Reading(0.05, 1e-6)
    for _ in range(3 * STUCK_SAMPLES):
        assert watch.update(1.0, STILL, {"d": same}) == ""          # one stamp, again
    assert not watch.failed


def test_a_clock_that_goes_back_starts_a_new_stream_and_keeps_the_failed():
    """Sim time back to 0 (a simulator restarted, the server still up): the readings are
    judged again from there (a stuck sensor found), a failed one stays failed."""
    watch = SensorWatch()
    for k in range(STUCK_SAMPLES):
        watch.update(100.0 + k * DT, STILL, {"rc": ob.Reading(0.0815, 1e-6)})
    assert set(watch.failed) == {"rc"}
    stuck = ob.Reading(0.0734, 1e-6)
    for k in range(STUCK_SAMPLES - 1):
        watch.update(k * DT, STILL, {"lf": stuck})
    assert "lf" not in watch.failed
    watch.update(STUCK_SAMPLES * DT, STILL, {"lf": stuck})
    assert set(watch.failed) == {"rc", "lf"}


def test_a_healthy_noisy_sensor_is_never_judged():
    rng = np.random.default_rng(5)
    watch = SensorWatch()
    for k, r in enumerate(noisy(rng, 5000)):
        assert watch.update(k * DT, np.array([k * 1e-4, 0, 0]), {"lf": r}) == ""


def test_nan_over_nan_time_and_nan_span_is_a_failed_sensor_and_less_of_either_is_not():
    speed = 2 * NAN_SPAN / NAN_TIME                  # m/s: NAN_SPAN in half of NAN_TIME
    nan = ob.Reading(math.nan, 0.0)

    def run(seconds, velocity, gap_at=None):
        watch, t, n = SensorWatch(), 0.0, 0
        while t < seconds:
            why = watch.update(t, np.array([velocity * t, 0.0, 0.0]), {"rf": nan})
            if why:
                return why, t
            n += 1
            t = n * DT + (1.0 if gap_at is not None and n * DT > gap_at else 0.0)
        return "", t

    why, when = run(2 * NAN_TIME, speed)
    assert why.startswith("rf read NaN for 3.0 s") and "has failed" in why
    assert when == pytest.approx(NAN_TIME, abs=1.5 * DT)            # the time, not the travel
    slow = 0.5 * NAN_SPAN / NAN_TIME
    assert run(1.5 * NAN_TIME, slow)[0] == ""           # 4.5 s, but 0.75 NAN_SPAN
    why, when = run(2.5 * NAN_SPAN / slow, slow)
    assert why and when == pytest.approx(NAN_SPAN / slow, abs=1.5 * DT)      # the span
    # A second between goals (samples more than GAP apart) counts no time.
    why, when = run(3 * NAN_TIME, speed, gap_at=1.0)
    assert why and when == pytest.approx(NAN_TIME + 1.0, abs=2 * DT)


def test_nan_while_the_tool_dithers_within_a_small_span_is_not_judged_however_long_its_path():
    """A spot held on an edge while the compliance rocks the tool 2 cm back and forth: its
    path passes NAN_SPAN many times over, its positions never span it."""
    watch, nan = SensorWatch(), ob.Reading(math.nan, 0.0)
    path, last = 0.0, None
    for k in range(int(4 * NAN_TIME / DT)):
        position = np.array([0.01 * math.sin(2 * math.pi * 2 * k * DT), 0.0, 0.0])  # 2 Hz
        path += 0.0 if last is None else float(np.linalg.norm(position - last))
        last = position
        assert watch.update(k * DT, position, {"rf": nan}) == ""
    assert path > 9 * NAN_SPAN
    # The same readings while the tool goes on past NAN_SPAN: judged.
    for k in range(int(4 * NAN_TIME / DT), int(8 * NAN_TIME / DT)):
        why = watch.update(k * DT, np.array([0.1 * (k * DT - 4 * NAN_TIME), 0.0, 0.0]),
                           {"rf": nan})
        if why:
            break
    assert why.startswith("rf read NaN") and watch.failed["rf"] == why


def test_the_span_is_the_diagonal_of_the_positions_box_and_a_gaps_jump_is_not_in_it():
    """NaN while the tool goes along the diagonal of the xy plane: judged when the
    positions' box's diagonal, not one side of it, reaches NAN_SPAN; the tool standing
    still on both sides of a second-long gap over which it moved 10 cm: never judged,
    however long."""
    nan = ob.Reading(math.nan, 0.0)
    watch, k, why = SensorWatch(), 0, ""
    samples = 1.5 * NAN_TIME / DT                          # NAN_SPAN after 4.5 s
    step = NAN_SPAN / samples / math.sqrt(2)               # along x and along y
    while not why and k < 3 * samples:
        why = watch.update(k * DT, np.array([k * step, k * step, 0.0]), {"rf": nan})
        k += 1
    assert why and k - 1 == pytest.approx(samples, abs=1.5)
    watch, t = SensorWatch(), 0.0
    for where in (STILL, np.array([0.1, 0.0, 0.0])):
        for _ in range(int(2 * NAN_TIME / DT)):
            assert watch.update(t, where, {"rf": nan}) == ""
            t += DT
        t += 1.0                                           # a gap: the robot moved
    assert not watch.failed


def test_a_valid_reading_ends_a_nan_stretch():
    watch, nan = SensorWatch(), ob.Reading(math.nan, 0.0)
    steps = int(0.9 * NAN_TIME / DT)
    position = lambda k: np.array([k * 1e-3, 0.0, 0.0])          # noqa: E731  10 cm/s
    for k in range(steps):
        assert watch.update(k * DT, position(k), {"rf": nan}) == ""
    assert watch.update(steps * DT, position(steps), {"rf": ob.Reading(0.05, 1e-6)}) == ""
    for k in range(steps + 1, 2 * steps):
        assert watch.update(k * DT, position(k), {"rf": nan}) == ""


def test_a_sensor_fault_is_fatal_to_recognition_and_an_error_of_the_sensing_server():
    assert failure_kind(ob.SENSOR_FAULT) == FATAL
    status = health.sensing_health(goal=None, phase="", goals=3, succeeded=2,
                                   last_cause=ob.SENSOR_FAULT, last_message="sensor fault: x",
                                   last_fault="sensor fault: x", driver_quiet=0.1,
                                   driver_timeout=2.0,
                                   failed_sensors={"lf": "lf is stuck: it read 0.07 m"})
    assert status.level == health.ERROR
    assert "sensor lf is stuck" in status.message
    assert dict(status.values)["failed sensors"] == "lf"
    fine = health.sensing_health(goal=None, phase="", goals=0, succeeded=0, last_cause=None,
                                 last_message="", last_fault="", driver_quiet=0.1,
                                 driver_timeout=2.0)
    assert fine.level != health.ERROR and dict(fine.values)["failed sensors"] == "none"


def test_the_thresholds_keep_a_margin_over_what_healthy_recognitions_read():
    """The module's measured healthy figures: NaN within a span of 34 mm at most (over
    0.8 s), 23 mm at most of those that lasted NAN_TIME; the span threshold past both,
    the time one no healthy stretch passes with its span; no reading repeated."""
    assert NAN_SPAN >= 1.4 * 0.034 and NAN_SPAN >= 2 * 0.023 and NAN_TIME >= 1.42
    assert sw.STUCK_SAMPLES >= 3


def test_a_goal_that_meets_a_stuck_sensor_ends_naming_it_and_so_does_the_next_at_once():
    """The sequencer's watch, shared by two goals as the server shares it: the first goal
    ends ``sensor fault`` at the STUCK_SAMPLES-th bit-identical noisy sample; the next
    ends at its first."""
    tool = sp.matrix_to_location(puma560.forward_kinematics(START_JOINTS,
                                                            SETTINGS.tool_in_flange))
    watch = SensorWatch()
    stuck = {"lf": ob.Reading(0.0734, 1e-6)}            # the others' readings change
    first = Sequencer(narrow_goal(), SETTINGS, watch)
    first.start(observation(0.0, tool, ranges=stuck, opening=0.06, joints=START_JOINTS))
    for k in range(1, STUCK_SAMPLES - 1):
        first.step(observation(0.01 * k, tool, ranges=stuck, opening=0.06,
                               joints=START_JOINTS))
    with pytest.raises(ob.SensingError) as ended:
        first.step(observation(0.01 * STUCK_SAMPLES, tool, ranges=stuck, opening=0.06,
                               joints=START_JOINTS))
    assert ended.value.cause == ob.SENSOR_FAULT and str(ended.value).startswith(
        "sensor fault: lf is stuck: it read 0.0734 m")
    with pytest.raises(ob.SensingError) as again:
        Sequencer(narrow_goal(), SETTINGS, watch).start(
            observation(1.0, tool, reading=0.07, opening=0.06, joints=START_JOINTS))
    assert again.value.cause == ob.SENSOR_FAULT
    # Its own watch: a goal alone starts with every sensor trusted.
    Sequencer(narrow_goal(), SETTINGS).start(observation(2.0, tool, opening=0.06,
                                                         joints=START_JOINTS))
