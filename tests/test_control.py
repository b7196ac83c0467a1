"""april_control's pure core: the damping law, sample pairing, stability, identification."""

import json
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from file_tools import parameter_table

from april_cli import rosenv
from april_control import compliance as law
from april_control import stability as st
from april_control.stability_cli import load_plant_models
from april_description.cell import load_cell
from april_description.config_file import ConfigError
from april_description.parameters import markdown

RANGES = law.sensor_ranges(load_cell())
WIDE = law.Limits(max_linear=10.0, max_angular=100.0)


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def frontal(c1, c2, setpoints=(0.05, 0.05)):
    return law.make_config(True, ["rf", "lf"], law.frontal_gain(c1, c2).ravel(), setpoints,
                           RANGES)


# --- the law ------------------------------------------------------------------------------------
def test_the_frontal_law_on_hand_made_readings():
    config = frontal(c1=2.0, c2=30.0)
    # Both 1 cm too far: only the approach, dz' = c1 (e_rf + e_lf) = 2 (-0.01 - 0.01).
    out = law.correction(config, {"rf": 0.06, "lf": 0.06}, RANGES, WIDE)
    np.testing.assert_allclose(out.twist, [0, 0, -0.04, 0, 0, 0], atol=1e-12)
    assert out.outcome == law.ACTIVE
    np.testing.assert_allclose(out.errors, [-0.01, -0.01])
    # RF far, LF near by as much: only the rotation, dthx' = -c2 e_rf + c2 e_lf.
    out = law.correction(config, {"rf": 0.06, "lf": 0.04}, RANGES, WIDE)
    np.testing.assert_allclose(out.twist, [0, 0, 0, 30.0 * 0.02, 0, 0], atol=1e-12)


@pytest.mark.parametrize("span", [0.012, 0.02, 0.072, 0.092])
def test_the_frontal_gain_scaled_to_the_span_turns_the_tool_alike_for_a_tilt(span):
    """A pair tilted 2 deg about the tool x, over a plane at 5 cm: its ranges differ by
    span tan(tilt); with c2 scaled by design_span / span, the turn rate the correction
    asks for is the design pair's, whatever the span (the loop's gain in angle kept)."""
    tilt, design = np.radians(2.0), 0.072
    gain = law.frontal_gain(-8.0, -100.0, span=span, design_span=design)
    np.testing.assert_array_equal(gain[2], [-8.0, -8.0])          # the sum: span-free
    config = law.make_config(True, ["rf", "lf"], gain.ravel(), [0.05, 0.05], RANGES)
    half = span / 2 * np.tan(tilt)
    out = law.correction(config, {"rf": 0.05 + half, "lf": 0.05 - half}, RANGES, WIDE)
    at_design = -100.0 * design * np.tan(tilt)                    # c2 (design span) tan
    assert out.twist[3] == pytest.approx(at_design, rel=1e-12)
    np.testing.assert_array_equal(law.frontal_gain(-8.0, -100.0, span=design,
                                                   design_span=design),
                                  law.frontal_gain(-8.0, -100.0))


@pytest.mark.parametrize(("span", "design", "words"), [
    (0.02, None, "give both span and design_span"),
    (0.0, 0.072, "must be finite and > 0"),
    (float("nan"), 0.072, "must be finite and > 0"),
])
def test_a_frontal_gain_for_no_span_is_refused(span, design, words):
    with pytest.raises(ValueError, match=words):
        law.frontal_gain(-8.0, -100.0, span=span, design_span=design)


def test_a_general_c_maps_any_sensors_to_any_twist_components():
    gain = np.zeros((6, 2))
    gain[1] = [1.5, -1.5]                   # internal pair centring the gripper along y
    config = law.make_config(True, ["rc", "lc"], gain.ravel(), [0.03, 0.03], RANGES)
    out = law.correction(config, {"rc": 0.02, "lc": 0.04, "rf": np.inf}, RANGES, WIDE)
    np.testing.assert_allclose(out.twist, [0, 1.5 * 0.01 - 1.5 * -0.01, 0, 0, 0, 0])


def test_corrections_saturate_keeping_their_direction():
    config = frontal(c1=-50.0, c2=-500.0)
    limits = law.Limits(max_linear=0.05, max_angular=0.5)
    out = law.correction(config, {"rf": 0.25, "lf": 0.2}, RANGES, limits)
    assert out.outcome == law.SATURATED
    assert out.detail == "linear and angular correction saturated"
    assert np.linalg.norm(out.twist[:3]) == pytest.approx(0.05)
    assert np.linalg.norm(out.twist[3:]) == pytest.approx(0.5)
    raw = config.gain @ out.errors
    np.testing.assert_allclose(np.sign(out.twist), np.sign(raw))


# Values exact in binary: setpoints 0.25, readings 0.125 or 0.25, so errors are 0.125 or 0 and
# every product below is exact; a norm equal to its limit compares equal.
EXACT = {"rf": 0.125, "lf": 0.25}          # e_rf = 0.125, e_lf = 0


def exact_frontal(c1, c2):
    return frontal(c1, c2, setpoints=(0.25, 0.25))


def test_only_the_part_past_its_limit_is_saturated():
    # vz = c1 e_rf = 0.5 m/s and wx = -c2 e_rf = -0.5 rad/s.
    config = exact_frontal(c1=4.0, c2=4.0)
    out = law.correction(config, EXACT, RANGES, law.Limits(max_linear=0.25, max_angular=1.0))
    assert out.outcome == law.SATURATED and out.detail == "linear correction saturated"
    np.testing.assert_array_equal(out.twist, [0, 0, 0.25, -0.5, 0, 0])
    out = law.correction(config, EXACT, RANGES, law.Limits(max_linear=1.0, max_angular=0.125))
    assert out.outcome == law.SATURATED and out.detail == "angular correction saturated"
    np.testing.assert_array_equal(out.twist, [0, 0, 0.5, -0.125, 0, 0])


def test_a_correction_exactly_at_its_limits_is_not_saturated():
    out = law.correction(exact_frontal(c1=4.0, c2=4.0), EXACT, RANGES,
                         law.Limits(max_linear=0.5, max_angular=0.5))
    assert out.outcome == law.ACTIVE and out.detail == ""
    np.testing.assert_array_equal(out.twist, [0, 0, 0.5, -0.5, 0, 0])
    np.testing.assert_array_equal(out.errors, [0.125, 0.0])


@pytest.mark.parametrize("reading", [0.02, 0.3])
def test_readings_at_the_ends_of_the_range_are_distances(reading):
    # RANGES is [0.02, 0.3] m for every sensor; a reading exactly at an end is valid.
    out = law.correction(frontal(2.0, 30.0), {"rf": reading, "lf": reading}, RANGES, WIDE)
    assert out.outcome == law.ACTIVE
    assert out.twist[2] == 2.0 * 2 * (0.05 - reading)        # vz = c1 (e_rf + e_lf), exact


@pytest.mark.parametrize(("reading", "named"), [
    (np.inf, "+inf (no return)"), (-np.inf, "-inf (too close)"), (np.nan, "nan"),
    (0.5, "0.5"),   # finite but past max_range: not a reading this sensor can give
])
def test_an_invalid_reading_gives_a_zero_correction_and_says_why(reading, named):
    out = law.correction(frontal(2.0, 30.0), {"rf": 0.05, "lf": reading}, RANGES, WIDE)
    np.testing.assert_array_equal(out.twist, np.zeros(6))
    assert out.outcome == law.INVALID_READING
    assert out.detail == f"lf read {named}: zero correction"
    # The errors d_s - d_c are reported all the same (NaN where the reading is NaN).
    np.testing.assert_array_equal(out.errors, [0.0, 0.05 - reading])


@pytest.mark.parametrize("reading", [0.3 + 1e-9, 0.02 - 1e-9])
def test_a_reading_just_past_an_end_of_the_range_is_invalid(reading):
    out = law.correction(frontal(2.0, 30.0), {"rf": reading, "lf": 0.05}, RANGES, WIDE)
    assert out.outcome == law.INVALID_READING and out.detail.startswith("rf read ")
    np.testing.assert_array_equal(out.twist, np.zeros(6))


def test_disabled_gives_zero():
    out = law.correction(law.DISABLED_CONFIG, {"rf": 0.05}, RANGES, WIDE)
    assert out.outcome == law.DISABLED and out.detail == ""
    np.testing.assert_array_equal(out.twist, np.zeros(6))
    assert out.errors.shape == (0,)


def test_sensor_ranges_come_from_the_cell():
    assert set(RANGES) == {"rf", "lf", "rc", "lc", "re", "le"}
    assert RANGES["rf"] == law.SensorRange(min_range=0.02, max_range=0.3)   # config/cell.yaml


def test_a_configuration_describes_itself():
    assert law.DISABLED_CONFIG.describe() == "compliance disabled: zero corrections"
    assert frontal(2.0, 30.0, setpoints=(0.05, 0.06)).describe() == (
        "compliance on rf, lf: setpoints rf 0.05 m, lf 0.06 m; "
        "C rows vz [2.0, 2.0]; wx [-30.0, 30.0]")
    gain = np.zeros((6, 2))
    gain[1] = [1 / 3, -1 / 3]                                     # rounded to 6 decimals
    config = law.make_config(True, ["rc", "lc"], gain.ravel(), [0.03, 0.04], RANGES)
    assert config.describe() == ("compliance on rc, lc: setpoints rc 0.03 m, lc 0.04 m; "
                                 "C rows vy [0.333333, -0.333333]")
    config = law.make_config(True, ["re"], np.zeros(6), [0.1], RANGES)
    assert config.describe() == "compliance on re: setpoints re 0.1 m; C rows all zero"


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"sensors": ["rf", "xf"]},
     "sensors: unknown sensor 'xf' (the cell has rf, lf, rc, lc, re, le)"),
    ({"sensors": ["rf", "rf"]}, "sensors: rf given more than once"),
    ({"sensors": ["rf", "lf", "rf", "lf"], "gain_matrix": [0.0] * 24,
      "setpoints": [0.05] * 4}, "sensors: lf, rf given more than once"),
    ({"gain_matrix": [1.0] * 10}, "gain_matrix: 10 values; C is 6 rows (vx vy vz wx wy wz) "
                                  "by 2 sensor column(s) = 12 values, row-major"),
    ({"gain_matrix": [0.0] * 5 + [np.nan] + [0.0] * 6},
     "gain_matrix[5] (row vz, column lf) is nan: C must be finite"),
    # A missing value (None, as YAML writes it) is not finite either: a ValueError, too.
    ({"gain_matrix": [0.0] * 6 + [None] + [0.0] * 5},
     "gain_matrix[6] (row wx, column rf) is nan: C must be finite"),
    ({"setpoints": [0.05]}, "setpoints: 1 values for 2 sensor(s)"),
    ({"setpoints": [0.05, 0.9]}, "setpoints: 0.9 m for lf is outside its range [0.02, 0.3] m"),
    ({"setpoints": [0.019, 0.05]},
     "setpoints: 0.019 m for rf is outside its range [0.02, 0.3] m"),
    ({"setpoints": [0.05, np.nan]}, "setpoints: nan m for lf is outside its range [0.02, 0.3] m"),
    ({"setpoints": [None, 0.05]}, "setpoints: nan m for rf is outside its range [0.02, 0.3] m"),
    ({"sensors": [], "gain_matrix": [], "setpoints": []},
     "sensors: enabling needs at least one sensor"),
])
def test_bad_compliance_requests_are_refused_naming_the_field(kwargs, message):
    request = {"sensors": ["rf", "lf"], "gain_matrix": law.frontal_gain(1, 1).ravel(),
               "setpoints": [0.05, 0.05], **kwargs}
    with pytest.raises(ValueError) as error:
        law.make_config(True, request["sensors"], request["gain_matrix"],
                        request["setpoints"], RANGES)
    assert str(error.value) == message


def test_a_request_becomes_the_configuration_it_asks_for():
    # C row-major: entry 2 i + j is row i (vx ... wz), column j (rc, lc).
    config = law.make_config(True, ["rc", "lc"], np.arange(12.0), [0.02, 0.3], RANGES)
    assert config.enabled and config.sensors == ("rc", "lc")
    np.testing.assert_array_equal(config.gain, np.arange(12.0).reshape(6, 2))
    np.testing.assert_array_equal(config.setpoints, [0.02, 0.3])   # the ends are allowed
    assert not law.DISABLED_CONFIG.enabled


def test_disable_ignores_the_other_fields():
    assert law.make_config(False, ["nonsense"], [np.nan], [], RANGES) is law.DISABLED_CONFIG


# --- samples in stamp order ---------------------------------------------------------------------
def test_the_limits_default_to_the_controllers_parameters():
    """Limits() is the node's saturation when nothing is set: the table's defaults."""
    table = law.PARAMETERS
    assert law.Limits() == law.Limits(table["max_linear_correction"].default,
                                      table["max_angular_correction"].default)
    assert (law.Limits().max_linear, law.Limits().max_angular) == (0.05, 0.5)
    assert table["max_sample_age"].default == 0.05
    assert (table["max_sample_age"].low, table["max_sample_age"].high) == (1e-3, 10.0)


def test_docs_list_the_controllers_parameter_table():
    """docs/control.md carries the controller's parameter table as rendered from it."""
    doc = Path(__file__).resolve().parents[1] / "docs" / "control.md"
    assert parameter_table(doc) == markdown(law.PARAMETERS)


def test_a_sample_holds_the_selected_readings_and_names_the_missing_ones():
    order = law.SampleOrder()
    sample = order.take(10, {"rf": 0.05, "rc": 0.1, "lf": 0.06}, ("rf", "lf"))
    assert sample.stamp == 10 and sample.readings == {"rf": 0.05, "lf": 0.06}   # rc: not
    assert sample.missing == ()                                                 # selected
    lost = order.take(20, {"rf": 0.05}, ("rf", "lf"))
    assert lost.readings == {"rf": 0.05} and lost.missing == ("lf",)
    nothing = order.take(30, {}, ())                   # disabled: every stamp answered
    assert nothing.stamp == 30 and nothing.readings == {} and nothing.missing == ()


def test_repeated_and_older_stamps_are_late_and_give_no_sample():
    order = law.SampleOrder()
    assert order.take(10, {"rf": 0.05}, ("rf",)).stamp == 10
    assert order.take(10, {"rf": 0.05}, ("rf",)) is None and order.late == 1   # a repeat
    assert order.take(5, {"rf": 0.05}, ("rf",)) is None and order.late == 2    # older
    assert order.take(11, {"rf": 0.05}, ("rf",)).stamp == 11 and order.late == 2
    assert order.last == 11


# --- stability of Table 1 -----------------------------------------------------------------------
def test_the_limits_of_table_1_are_the_papers_c_far():
    far = st.TABLE_1["far"]
    assert st.stability_limit(far["z"], "z") == pytest.approx(st.PAPER_C_FAR["c1"], abs=1e-3)
    assert st.stability_limit(far["theta"], "theta") == pytest.approx(
        st.PAPER_C_FAR["c2"], abs=1e-3)
    near = st.TABLE_1["near"]
    assert st.stability_limit(near["z"], "z") == pytest.approx(0.1649, abs=1e-4)
    assert st.stability_limit(near["theta"], "theta") == pytest.approx(0.2241, abs=1e-4)


def test_the_root_locus_crosses_the_unit_circle_at_the_limit():
    for location in ("far", "near"):
        for axis in ("z", "theta"):
            model = st.TABLE_1[location][axis]
            limit = st.stability_limit(model, axis)
            assert st.spectral_radius(model, axis, 0.99 * limit) < 1.0
            assert st.spectral_radius(model, axis, 1.01 * limit) > 1.0
            assert st.spectral_radius(model, axis, -0.01 * limit) >= 1.0  # other sign


def test_the_full_closed_loop_splits_into_the_two_axes():
    far = st.TABLE_1["far"]
    c1, c2 = 0.1, 0.15
    full = np.sort_complex(np.linalg.eigvals(st.full_closed_loop(far["z"], far["theta"], c1,
                                                                 c2)))
    axes = np.sort_complex(np.concatenate([
        np.linalg.eigvals(st.axis_closed_loop(far["z"], "z", c1)[0]),
        np.linalg.eigvals(st.axis_closed_loop(far["theta"], "theta", c2)[0])]))
    np.testing.assert_allclose(full, axes, atol=1e-9)


def test_the_gain_without_overshoot_is_the_largest_that_does_not_overshoot():
    model = st.TABLE_1["far"]["z"]
    smooth = st.largest_gain_without_overshoot(model, "z")
    assert 0 < smooth < st.stability_limit(model, "z")
    at = st.step_response(model, "z", smooth, 600)
    assert st.overshoot(at, st.steady_state(model, "z", smooth)) <= 1e-3
    past = st.step_response(model, "z", 1.2 * smooth, 600)
    assert st.overshoot(past, st.steady_state(model, "z", 1.2 * smooth)) > 1e-3


def test_an_axis_no_gain_stabilizes_has_no_limit():
    unstable = st.PlantModel("growing", (-2.5, 1.0, 0.0), (0.1, 0.0, 0.0))  # pole at 2
    assert np.isnan(st.stability_limit(unstable, "z"))


# --- identification -----------------------------------------------------------------------------
PLANT = st.PlantModel("test", (-1.5, 0.52, 0.0), (0.02, 0.01, 0.0))


def test_least_squares_recovers_an_arx_model_with_its_standard_deviations(rng):
    u = st.prbs(4000, 5, rng)
    y = st.simulate_arx(PLANT, u, noise=rng.normal(0, 0.002, 4000))
    model = st.identify_arx(u, y)
    truth = np.r_[PLANT.a, PLANT.b]
    found, std = np.r_[model.a, model.b], np.r_[model.a_std, model.b_std]
    assert np.all(std > 0)
    assert np.all(np.abs(found - truth) < 4 * std), (found, std)
    assert model.residual_std == pytest.approx(0.002, rel=0.1)


def test_with_noise_on_the_output_least_squares_is_biased_and_output_error_is_not(rng):
    u = st.prbs(4000, 8, rng)
    clean = st.simulate_arx(PLANT, u)
    y = clean + rng.normal(0, 0.05, 4000)      # about the size of one sample's change
    truth = st.stability_limit(PLANT, "z")
    ls = st.stability_limit(st.identify_arx(u, y), "z")
    oe = st.stability_limit(st.identify_output_error(u, y), "z")
    assert abs(oe - truth) < 0.03 * abs(truth)
    assert abs(ls - truth) > 3 * abs(oe - truth)


def test_identification_refuses_bad_records():
    with pytest.raises(ValueError, match="one length"):
        st.identify_arx(np.zeros(50), np.zeros(40))
    with pytest.raises(ValueError, match="finite"):
        st.identify_arx(np.r_[np.zeros(49), np.nan], np.zeros(50))
    with pytest.raises(ValueError, match="does not excite"):
        st.identify_arx(np.zeros(200), np.ones(200))
    with pytest.raises(ValueError, match="unknown 'ml'"):
        st.identify_arx(np.zeros(200), np.ones(200), method="ml")


# --- the stability command -----------------------------------------------------------------------
def stability_command(*args) -> subprocess.CompletedProcess:
    """``april run april_control stability ARGS`` as users run it, with the project's DDS
    settings. The command starts no ROS node, so it needs no domain of its own (nor the node
    harness, which the mutation runs of this file do not load)."""
    script = shutil.which("april")
    command = [script] if script else [sys.executable, "-m", "april_cli.main"]
    env = dict(os.environ)
    rosenv.apply(env)
    return subprocess.run([*command, "run", "april_control", "stability", *args], env=env,
                          capture_output=True, text=True, timeout=60, check=False)


def test_stability_json_gives_the_limits_per_location():
    out = stability_command("--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert set(result) == {"far", "near", "no_overshoot"}
    assert result["far"]["c1_max"] == pytest.approx(0.178, abs=1e-3)
    assert result["far"]["c2_max"] == pytest.approx(0.196, abs=1e-3)
    assert set(result["no_overshoot"]) == {"c1", "c2"}
    assert 0 < result["no_overshoot"]["c1"] < result["near"]["c1_max"]


def test_stability_plots_draw_the_root_locus_and_the_step_responses(tmp_path):
    out = stability_command("--plots", str(tmp_path))
    assert out.returncode == 0, out.stderr
    for name in ("root_locus.png", "step_responses.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_stability_reads_other_models_and_refuses_a_bad_file(tmp_path):
    good = tmp_path / "models.yaml"
    good.write_text("somewhere:\n  z: {a: [-1.5, 0.52, 0.0], b: [0.02, 0.01, 0.0]}\n"
                    "  theta: {a: [-1.5, 0.52, 0.0], b: [-0.02, -0.01, 0.0]}\n")
    models = load_plant_models(good)
    assert st.stability_limit(models["somewhere"]["z"], "z") == pytest.approx(
        st.stability_limit(PLANT, "z"))
    out = stability_command("--json", "--models", str(good))
    assert out.returncode == 0 and "somewhere" in json.loads(out.stdout)
    bad = tmp_path / "bad.yaml"
    bad.write_text("far:\n  z: {a: [-1.5, 0.52], b: [0.02, 0.01, 0.0]}\n")
    with pytest.raises(ConfigError, match=r"far.z.a: expected a list of 3"):
        load_plant_models(bad)
    out = stability_command("--models", str(bad))
    assert out.returncode == 1 and f"stability: error: {bad}: far.z.a" in out.stderr
    assert "Traceback" not in out.stderr
