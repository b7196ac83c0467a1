"""Each node's health rule (pure): the level a person sees for what the node counted."""

import pytest

from april_control.health import SATURATED_SHARE, controller_health
from april_description import robot_states
from april_description.health import ERROR, OK, WARN, Status, Tally, judged
from april_recognition.health import SLOW_DECISION, recognition_node_health, recognize_health
from april_sensing import observations as ob
from april_sensing.health import sensing_health
from april_sim.health import driver_health


def test_a_tally_reports_what_came_since_the_last_report_and_keeps_the_total():
    t = Tally("late")
    t.add("late")
    t.add("steps", 3)
    assert t.report() == {"late": 1, "steps": 3}
    t.add("late", 2)
    assert t.report() == {"late": 2, "steps": 0}
    assert t.total == {"late": 3, "steps": 3}
    t.set_total("steps", 10)                 # counted elsewhere (the simulator's steps)
    assert t.report() == {"late": 0, "steps": 7}


def test_judged_takes_the_worst_level_and_names_only_its_findings():
    s = judged([(WARN, "late"), (ERROR, "contact"), (WARN, "slow"), (ERROR, "stopped")],
               [("rate", 2.0), ("on", True), ("n", 3)], fine="fine")
    assert s.level == ERROR and s.message == "contact; stopped"
    assert s.values == (("rate", "2"), ("on", "yes"), ("n", "3"))
    assert judged([], [], fine="all well") == Status(OK, "all well", ())
    assert judged([(OK, "noted")], [], fine="all well").message == "all well"


def _driver(counts, state=robot_states.MOVING, detail="", elapsed=1.0, **kw):
    return driver_health(counts, elapsed, time_mode="synchronous", sim_time=12.0,
                         period=0.01, contacts=kw.pop("contacts", 0), state=state,
                         detail=detail, **kw)


def test_the_driver_is_ok_while_it_steps_and_gives_its_rate_against_real_time():
    s = _driver({"steps": 250, "moving": 250})
    assert s.level == OK and s.message == "stepping, robot moving"
    assert s.value("steps per second") == "250"
    assert s.value("real-time factor") == "2.5"        # 250 steps of 10 ms in 1 s


def test_the_driver_stopped_by_a_contact_is_an_error_and_a_safety_stop_a_warning():
    contact = _driver({"steps": 100, "contact": 100}, robot_states.CONTACT,
                      "contact: finger touched box_1", contacts=1)
    assert contact.level == ERROR and "finger touched box_1" in contact.message
    assert contact.value("contacts") == "1"
    stop = _driver({"steps": 100, "moving": 99, "singularity": 1}, robot_states.MOVING,
                   last_stop="Jacobian condition 80 > 50")
    assert stop.level == WARN
    assert "stopped in 1 steps (1 singularity)" in stop.message
    assert "Jacobian condition 80" in stop.message
    # The stop was in an earlier report: the robot moves again, and it is OK.
    assert _driver({"steps": 100, "moving": 100}, last_stop="Jacobian").level == OK


def test_the_driver_warns_of_late_commands_and_of_no_step():
    late = _driver({"steps": 90, "moving": 90, "late": 1})
    assert late.level == WARN and late.message.startswith("1 steps went on")
    stalled = _driver({"steps": 0}, elapsed=1.0)
    assert stalled.level == WARN and stalled.message == "no step in the last 1.0 s"
    assert stalled.value("steps per second") == "0"
    starting = _driver({"steps": 0}, waiting_for="a compliance controller")
    assert starting.message == ("no step in the last 1.0 s: waiting for a compliance "
                                "controller")


def _controller(counts, enabled=True, elapsed=1.0):
    return controller_health(counts, elapsed, enabled=enabled, sensors=("rf", "lf"),
                             samples=500, zeroed=4)


def test_the_controller_enabled_without_samples_is_an_error_and_disabled_is_ok():
    quiet = _controller({}, enabled=True)
    assert quiet.level == ERROR and "no range sample" in quiet.message
    assert _controller({}, enabled=False).level == OK
    running = _controller({"active": 100})
    assert running.level == OK and running.message == "enabled on rf, lf"
    assert running.value("samples per second") == "100"


def test_the_controller_warns_of_zeroed_samples_and_of_a_law_at_its_limits():
    zeroed = _controller({"active": 97, "missing_reading": 2, "stale": 1})
    assert zeroed.level == WARN
    assert zeroed.message == ("3 of 100 samples answered with a zero correction (2 missing, "
                              "1 stale)")
    half = int(SATURATED_SHARE * 100)
    assert _controller({"active": 100 - half, "saturated": half}).level == OK
    most = _controller({"active": 99 - half, "saturated": half + 1})
    assert most.level == WARN and f"saturated in {half + 1} of 100" in most.message


def _sensing(**kw):
    args = {"goal": None, "phase": "", "goals": 3, "succeeded": 2, "last_cause": "",
            "last_message": "plane sensed", "last_fault": "", "driver_quiet": 0.01,
            "driver_timeout": 2.0}
    return sensing_health(**{**args, **kw})


@pytest.mark.parametrize("cause, level", [
    ("", OK), (ob.NOT_FOUND, OK), (ob.OUT_OF_REACH, OK), (ob.BAD_GOAL, OK),
    (ob.ROBOT_STOPPED, WARN), (ob.CONTACT, ERROR), (ob.DRIVER_SILENT, ERROR),
    (ob.CONTROLLER_SILENT, ERROR)])
def test_the_sensing_servers_level_is_its_last_goals_fault_not_its_answer(cause, level):
    s = _sensing(last_cause=cause, last_message=f"{cause}: detail")
    assert s.level == level
    assert s.value("last goal") == ("succeeded" if not cause else f"{cause}: detail")


def test_the_sensing_server_warns_of_a_silent_driver_and_of_a_goal_that_waits():
    assert _sensing(driver_quiet=2.5).level == WARN
    assert _sensing(driver_quiet=1.5).level == OK
    waiting = _sensing(goal="edge", phase="waiting for the driver (/april/driver_state)")
    assert waiting.level == WARN and waiting.message.startswith("the edge goal is waiting")
    running = _sensing(goal="edge", phase="approach")
    assert running.level == OK and running.message == "sensing an edge (approach)"
    assert _sensing().message == "idle" and _sensing().value("goal") == "none"


def _recognize(**kw):
    args = {"running": None, "objects": [("footprint 1", 1, "recognized: box")],
            "decision_seconds": [0.2, 0.4], "decisions": 9, "last_end": (True, "recognized"),
            "faulted": False}
    return recognize_health(**{**args, **kw})


def test_the_recognize_servers_level_is_its_last_ends():
    ok = _recognize()
    assert ok.level == OK and ok.message == "idle"
    assert ok.value("decision time, mean (s)") == "0.3"
    assert ok.value("decision time, max (s)") == "0.4"
    unanswered = _recognize(last_end=(False, "feature budget spent"))
    assert unanswered.level == WARN and "feature budget spent" in unanswered.message
    fault = _recognize(last_end=(False, "contact: finger"), faulted=True)
    assert fault.level == ERROR and "contact: finger" in fault.message
    # While a goal runs, the last one's end is not what the server is doing.
    running = _recognize(running="recognize scene", last_end=(False, "budget spent"),
                         objects=[("footprint 1", 3, None), ("footprint 2", 1, "recognized")])
    assert running.level == OK and running.message == "recognize scene: 2 objects"
    assert running.value("objects") == ("footprint 1: 3 hypotheses left, footprint 2: "
                                        "recognized")


def test_a_slow_decision_is_a_warning():
    assert _recognize(decision_seconds=[SLOW_DECISION * 0.99]).level == OK
    slow = _recognize(decision_seconds=[0.1, SLOW_DECISION * 1.2])
    assert slow.level == WARN and slow.message.startswith("a decision took 6.0 s")


def test_the_recognition_node_warns_of_refused_inputs():
    assert recognition_node_health(features=2, hypotheses=3, best="box, probability 0.9",
                                   refused=0, refused_last="").level == OK
    s = recognition_node_health(features=2, hypotheses=3, best="", refused=1,
                                refused_last="feature refused: covariance not PSD")
    assert s.level == WARN and "covariance not PSD" in s.message
