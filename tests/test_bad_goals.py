"""Malformed goals and inputs, drawn by hypothesis: the pure checks refuse every one with
a message naming the field, and never raise anything else (a traceback would reach the
node). The seeded campaign over ROS is the bench's (benchmarks/faults.py)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import april_spmodel as sp
from april_description import puma560
from april_description.cell import load_cell
from april_interfaces.msg import Footprint
from april_recognition.conversions import prior_from_msg
from april_recognition.sensed import InputError
from april_sensing import goals as strat
from april_sensing import observations as ob
from april_sensing import planning as pl

SETTINGS = pl.Settings.from_cell(load_cell())
NON_FINITE = st.sampled_from([float("nan"), float("inf"), float("-inf")])


def sense_fields() -> dict:
    """A good SenseFeature goal's fields (check_goal's arguments): a plane at the box top."""
    x = np.array([0.62, -0.05, 0.26, 0.0, 0.0, 0.3])
    position, quaternion, ros_cov = sp.to_pose_with_covariance(x, np.eye(6) * 1e-4)
    return dict(kind=sp.PLANE, position=list(position), quaternion=list(quaternion),
                ros_covariance=list(ros_cov.ravel()), length=0.0, standoff=0.05,
                speed_limit=0.0, timeout=0.0, opening=0.0, width=0.0)


#: check_goal's argument -> the goal field a message about it names.
SENSE_FIELD_NAMES = {"position": "hypothesis.pose.position",
                     "quaternion": "hypothesis.pose.orientation",
                     "ros_covariance": "hypothesis.covariance"}


@st.composite
def bad_sense_goals(draw) -> tuple:
    """``(fields, the field named)``: a good goal with one field made bad."""
    fields = sense_fields()
    how = draw(st.sampled_from(["non-finite scalar", "negative", "non-finite vector",
                                "kind", "not PSD", "asymmetric", "not unit", "standoff",
                                "opening", "off the table"]))
    if how == "non-finite scalar":
        name = draw(st.sampled_from(["length", "standoff", "speed_limit", "timeout",
                                     "opening", "width"]))
        fields[name] = draw(NON_FINITE)
    elif how == "negative":
        name = draw(st.sampled_from(["length", "speed_limit", "timeout", "opening",
                                     "width"]))
        fields[name] = -draw(st.floats(1e-9, 1e9))
    elif how == "non-finite vector":
        name = draw(st.sampled_from(["position", "quaternion", "ros_covariance"]))
        values = list(fields[name])
        values[draw(st.integers(0, len(values) - 1))] = draw(NON_FINITE)
        fields[name] = values
    elif how == "kind":
        name = "kind"
        fields[name] = draw(st.integers(3, 255) | st.integers(-2**31, -1))
    elif how in ("not PSD", "asymmetric"):
        name = "ros_covariance"
        cov = np.reshape(fields[name], (6, 6)).copy()
        i = draw(st.integers(0, 5))
        if how == "not PSD":
            cov[i, i] = -draw(st.floats(1e-3, 1e3))
        else:
            j = (i + draw(st.integers(1, 5))) % 6
            cov[i, j] += draw(st.floats(1e-3, 1e3))
        fields[name] = list(cov.ravel())
    elif how == "not unit":
        name = "quaternion"
        fields[name] = list(np.asarray(fields[name]) * draw(st.floats(1.01, 1e6)))
    elif how == "standoff":
        name = "standoff"
        fields[name] = draw(st.floats(-1e3, SETTINGS.guard_distance) | st.floats(0.5, 1e6))
    elif how == "opening":
        name = "opening"
        fields[name] = draw(st.floats(SETTINGS.travel[1] + 1e-6, 1e3))
    else:                       # far beyond the robot's reach, in any direction
        name = "position"
        direction = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)]) + [1e-3, 0, 0]
        distance = draw(st.floats(2.0, 1e6))
        fields[name] = list(puma560.SHOULDER + distance * direction
                            / np.linalg.norm(direction))
    return fields, SENSE_FIELD_NAMES.get(name, name)


@settings(max_examples=400, deadline=None)
@given(bad_sense_goals())
def test_every_malformed_sensing_goal_is_refused_naming_its_field(case):
    fields, named = case
    try:
        strat.check_goal(**fields, settings=SETTINGS)
    except ob.SensingError as error:
        assert error.cause == ob.BAD_GOAL
        assert named in str(error), (named, str(error))
    else:
        raise AssertionError(f"accepted a goal with a bad {named}: {fields}")


def good_footprint() -> Footprint:
    return Footprint(id=3, x=0.6, y=0.0, yaw=0.2, covariance=[2.5e-5, 0, 0, 0, 2.5e-5, 0,
                                                              0, 0, 1.2e-3],
                     length=0.16, width=0.12, area=0.0192, size_std=0.005, middle=0.001)


@st.composite
def bad_footprints(draw) -> tuple:
    """``(Footprint, the field named)``: the vision's good footprint with one field bad."""
    msg = good_footprint()
    how = draw(st.sampled_from(["non-finite", "covariance", "not positive", "size_std"]))
    if how == "non-finite":
        name = draw(st.sampled_from(["x", "y", "yaw", "length", "width", "area",
                                     "size_std", "middle"]))
        setattr(msg, name, draw(NON_FINITE))
    elif how == "covariance":
        name = "covariance"
        cov = np.reshape(msg.covariance, (3, 3)).copy()
        i = draw(st.integers(0, 2))
        cov[i, i] = draw(NON_FINITE | st.floats(-1e3, 0.0))
        msg.covariance = list(cov.ravel())
    elif how == "not positive":
        name = draw(st.sampled_from(["length", "width"]))
        setattr(msg, name, -draw(st.floats(0.0, 1e3)))
        name = "length and width"
    else:
        name = "size_std"
        msg.size_std = -draw(st.floats(1e-9, 1e3))
    return msg, name


@settings(max_examples=300, deadline=None)
@given(bad_footprints())
def test_every_malformed_footprint_is_refused_naming_its_field(case):
    msg, named = case
    try:
        prior_from_msg(msg)
    except InputError as error:
        assert str(error).startswith("footprint 3: ") and named in str(error), str(error)
    else:
        raise AssertionError(f"accepted a footprint with a bad {named}: {msg}")


def test_the_good_goal_and_footprint_the_cases_start_from_are_taken():
    """Each case changes one field of these: what refuses it is that field."""
    assert strat.check_goal(**sense_fields(), settings=SETTINGS).kind == sp.PLANE
    assert prior_from_msg(good_footprint()).size is not None
