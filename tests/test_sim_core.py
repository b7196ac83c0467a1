"""april_sim's pure core: range model, controller response, resolved rate, scenes, vision."""

import dataclasses
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import shapely
from file_tools import edited_copy, parameter_table
from sim_tools import make_sim

import april_spmodel as sp
from april_description import puma560
from april_description import robot_states as rc_states
from april_description.cell import load_cell
from april_description.config_file import ConfigError, share_file
from april_description.footprints import area_moments
from april_description.models import load_models
from april_description.parameters import defaults, markdown
from april_sim import robot_controller as rc
from april_sim import settings
from april_sim.range_model import Reading, cone_rays, make_reading, make_readings
from april_sim.raycast import EDGE_TOLERANCE, TriangleScene, box_triangles
from april_sim.scene import SceneObject, load_scene, object_pose, polygons_overlap
from april_sim.vision import (
    blobs,
    fold_half_turn,
    footprint_of,
    footprints_of,
    union_shape,
)

CELL = load_cell()
MODEL = CELL.sensor("rf").model
QUIET = dataclasses.replace(MODEL, noise_std=0.0)
SCENE_FILE = share_file("april_sim", rc.__file__, "config", "scenes", "default.yaml")


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def beam(model, distances, cos=1.0, reflectance=1.0):
    _, weights = cone_rays(model.field_of_view, model.ray_rings)
    n = len(weights)
    return weights, np.broadcast_to(np.asarray(distances, float), (n,)).copy(), \
        np.full(n, cos), np.full(n, reflectance)


# --- ray cast --------------------------------------------------------------------------------
def signed_volume(triangles) -> float:
    return float(np.einsum("ij,ij->i", triangles[:, 0],
                           np.cross(triangles[:, 1], triangles[:, 2])).sum() / 6.0)


def test_the_simulators_settings_default_to_its_parameters():
    """SimConfig() is the node's configuration when nothing is set: every field is set by
    one parameter and defaults to it; sim_config of the defaults is SimConfig()."""
    fields = {f.name for f in dataclasses.fields(settings.SimConfig)}
    assert set(settings.CONFIG_FIELDS.values()) == fields
    assert set(settings.CONFIG_FIELDS) <= set(settings.PARAMETERS)
    config = settings.SimConfig()
    for name, field in settings.CONFIG_FIELDS.items():
        assert getattr(config, field) == settings.PARAMETERS[name].default, name
    assert settings.sim_config(defaults(settings.PARAMETERS)) == config
    assert (config.period, config.delay_samples, config.max_joint_velocity) == (
        0.01, 3, (1.0, 1.0, 1.0, 2.0, 2.0, 2.0))
    assert settings.PARAMETERS["time_mode"].choices == ("lockstep", "synchronous", "realtime")


@pytest.mark.parametrize(("changes", "message"), [
    ({"max_joint_velocity": (1.0,) * 5}, r"parameter max_joint_velocity: expected 6 finite "
                                         r"values > 0, got \[1.0, 1.0, 1.0, 1.0, 1.0\]"),
    ({"max_joint_acceleration": (5.0,) * 5 + (float("inf"),)},
     "parameter max_joint_acceleration: expected 6 finite values > 0, got"),
    ({"max_joint_velocity": (1.0,) * 5 + (0.0,)}, "parameter max_joint_velocity: expected"),
    ({"hard_stop_singularity_threshold": 30.0},
     "hard_stop_singularity_threshold must exceed lower_singularity_threshold"),
])
def test_sim_config_refuses_what_the_ranges_cannot_say(changes, message):
    with pytest.raises(ValueError, match=message):
        settings.sim_config({**defaults(settings.PARAMETERS), **changes})


def test_docs_list_the_simulators_parameter_table():
    """docs/sim.md carries the simulator's parameter table as rendered from it."""
    doc = Path(__file__).resolve().parents[1] / "docs" / "sim.md"
    assert parameter_table(doc) == markdown(settings.PARAMETERS)


def test_box_triangles_close_the_box_wound_outwards():
    """12 triangles whose signed volume is the box's (outward winding), each on a face."""
    tri = box_triangles([0.3, -0.2, 0.1], [0.05, 0.1, 0.02])
    assert tri.shape == (12, 3, 3)
    assert signed_volume(tri) == pytest.approx(0.1 * 0.2 * 0.04, rel=1e-12)
    on_face = np.isclose(np.abs(tri - [0.3, -0.2, 0.1]), [0.05, 0.1, 0.02]).all(axis=1)
    assert on_face.any(axis=1).all()           # the three vertices share a face coordinate


def test_rays_meet_the_first_front_face_at_its_distance_and_incidence():
    """A 10 cm cube at the origin, body 7: straight down from 0.3 m meets the top at 0.25 m;
    tilted 30 deg (from 10 cm aside) at cos 30; from beside the cube nothing; past
    ``length`` nothing; from inside the cube nothing (its faces are hit from outside
    only)."""
    scene = TriangleScene(box_triangles([0, 0, 0], [0.05] * 3), np.full(12, 7))
    tilt = np.radians(30.0)
    origins = np.array([[0.01, 0.02, 0.3], [-0.1, 0.0, 0.3], [0.2, 0.0, 0.3],
                        [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    directions = np.array([[0, 0, -1], [np.sin(tilt), 0, -np.cos(tilt)], [0, 0, -1],
                           [0, 0, -1], [0, 0, -1]], float)
    lengths = [0.3, 0.3, 0.3, 0.2, 0.3]
    for o, d, length, expected in zip(origins, directions, lengths,
                                      [0.25, 0.25 / np.cos(tilt), np.inf, np.inf, np.inf],
                                      strict=True):
        dist, cos, body = scene.cast(o[None], d[None], length)
        assert dist[0] == pytest.approx(expected, abs=1e-12)
        if np.isfinite(expected):
            assert body[0] == 7
            assert cos[0] == pytest.approx(abs(d[2]), abs=1e-12)
        else:
            assert (body[0], cos[0]) == (-1, 0.0)


def test_a_ray_through_the_diagonal_two_triangles_share_does_not_slip_through():
    """The top face's two triangles share a diagonal: rays on it, and within the tolerance
    of it, hit; a ray just outside the face's edge misses."""
    scene = TriangleScene(box_triangles([0, 0, 0], [0.05] * 3), np.zeros(12))
    cube = box_triangles([0, 0, 0], [0.05] * 3)
    top = cube[np.all(cube[:, :, 2] == 0.05, axis=1)]       # the +z face's pair
    assert len(top) == 2
    shared = [v for v in top[0].tolist() if v in top[1].tolist()]
    assert len(shared) == 2                                 # the diagonal
    a, b = np.array(shared)
    along = np.linspace(0.0, 1.0, 11)[:, None]
    points = a + along * (b - a)
    down = np.tile([0.0, 0.0, -1.0], (len(points), 1))
    dist, _, body = scene.cast(points + [0, 0, 0.1], down, 0.3)
    assert np.all(body == 0) and dist == pytest.approx(np.full(len(points), 0.1))
    # Beside the face's x = 0.05 edge: 1.2 tolerances out misses, half a tolerance out
    # and ten in hit (the tolerance is a distance, m, whatever the edge's length).
    near_edge = np.array([[0.05 + 1.2 * EDGE_TOLERANCE, 0.0, 0.2],
                          [0.05 + 0.5 * EDGE_TOLERANCE, 0.0, 0.2],
                          [0.05 - 10 * EDGE_TOLERANCE, 0.0, 0.2]])
    dist, _, body = scene.cast(near_edge, down[:3], 0.3)
    assert body.tolist() == [-1, 0, 0]


def test_the_nearest_body_along_a_ray_is_the_one_reported():
    """Two cubes one behind the other along the ray: the near one (body 1) is hit, and
    without it the far one (body 2) at its own distance."""
    near = box_triangles([0, 0, 0.2], [0.02] * 3)
    far = box_triangles([0, 0, 0.0], [0.05] * 3)
    both = TriangleScene(np.concatenate([far, near]), np.repeat([2, 1], 12))
    dist, _, body = both.cast([[0, 0, 0.5]], [[0, 0, -1]], 1.0)
    assert (body[0], dist[0]) == (1, pytest.approx(0.28))
    dist, _, body = TriangleScene(far, np.full(12, 2)).cast([[0, 0, 0.5]], [[0, 0, -1]], 1.0)
    assert (body[0], dist[0]) == (2, pytest.approx(0.45))


def slab_cast(centre, half, rotation, origin, direction, length):
    """The distance and incidence cosine along a ray to a rotated box, by slabs."""
    o = rotation.T @ (origin - centre)
    d = rotation.T @ direction
    with np.errstate(divide="ignore"):
        t1, t2 = (-half - o) / d, (half - o) / d
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    enter, leave = near.max(), far.min()
    if enter < 0 or enter > leave or enter > length:
        return np.inf, 0.0
    return enter, abs(d[int(np.argmax(near))])


def test_rays_in_every_direction_meet_a_turned_box_where_its_slabs_say(rng):
    """2,000 rays from random points outside a box turned about a random axis, aimed at
    random points near it: hit or miss, distance and incidence as the slab method gives
    them (to 1e-9), the box's faces made of the triangles turned with it."""
    axis = rng.normal(size=3)
    rotation = sp.rotation_vector_to_matrix(axis / np.linalg.norm(axis) * 0.7)
    centre, half = np.array([0.4, -0.2, 0.3]), np.array([0.05, 0.08, 0.03])
    scene = TriangleScene(box_triangles([0, 0, 0], half) @ rotation.T + centre, np.full(12, 3))
    aims = centre + rng.uniform(-0.12, 0.12, (2000, 3))
    origins = centre + rng.normal(0.0, 0.2, (2000, 3))
    inside = np.all(np.abs((origins - centre) @ rotation) < half, axis=1)
    origins, aims = origins[~inside], aims[~inside]
    directions = (aims - origins) / np.linalg.norm(aims - origins, axis=1)[:, None]
    dist, cos, body = scene.cast(origins, directions, 0.3)
    expected = np.array([slab_cast(centre, half, rotation, o, d, 0.3)
                         for o, d in zip(origins, directions, strict=True)])
    hit = np.isfinite(expected[:, 0])
    assert 300 < hit.sum() < len(hit) - 300                 # both kinds, many of each
    np.testing.assert_array_equal(np.isfinite(dist), hit)
    np.testing.assert_allclose(dist[hit], expected[hit, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cos[hit], expected[hit, 1], rtol=0, atol=1e-9)
    assert np.all(body[hit] == 3) and np.all(body[~hit] == -1) and np.all(cos[~hit] == 0)


def test_a_ray_in_a_face_plane_meets_nothing_there_and_warns_of_nothing():
    """Along the top face, in its plane (n . d = 0, a division by zero inside), a ray
    meets only the far side face; numpy's warnings are errors here."""
    scene = TriangleScene(box_triangles([0, 0, 0], [0.05] * 3), np.zeros(12))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dist, cos, _ = scene.cast([[-0.2, 0.0, 0.05]], [[1.0, 0.0, 0.0]], 0.3)
        assert dist[0] == pytest.approx(0.15) and cos[0] == pytest.approx(1.0)
        dist, _, body = scene.cast([[-0.2, 0.3, 0.05]], [[1.0, 0.0, 0.0]], 0.3)
        assert (dist[0], body[0]) == (np.inf, -1)


def test_the_ends_of_a_ray_count_a_face_at_zero_and_at_its_length():
    """A ray that starts on the top face, into the cube, meets it at 0; a face exactly
    ``length`` away is met; a hair less long, not."""
    scene = TriangleScene(box_triangles([0, 0, 0], [0.05] * 3), np.zeros(12))
    down = [[0.0, 0.0, -1.0]]
    assert scene.cast([[0.01, 0.0, 0.05]], down, 0.3)[0][0] == 0.0
    length = 0.3 - 0.05                          # as the cast computes it, to the bit
    assert scene.cast([[0.01, 0.0, 0.3]], down, length)[0][0] == length
    assert scene.cast([[0.01, 0.0, 0.3]], down, np.nextafter(length, 0.0))[0][0] == np.inf


def test_no_rays_or_no_triangles_cast_to_nothing():
    """Zero rays give empty arrays; a scene without triangles (or only degenerate ones)
    gives every ray no hit."""
    scene = TriangleScene(box_triangles([0, 0, 0], [0.05] * 3), np.zeros(12))
    dist, cos, body = scene.cast(np.empty((0, 3)), np.empty((0, 3)), 0.3)
    assert dist.shape == cos.shape == body.shape == (0,)
    flat = TriangleScene([[[0, 0, 0], [1, 0, 0], [2, 0, 0]]], [5])     # collinear
    assert len(flat.bodies) == 0
    dist, cos, body = flat.cast([[0, 0, 1.0], [0, 1, 1.0]], [[0, 0, -1.0]] * 2, 2.0)
    assert dist.tolist() == [np.inf] * 2 and cos.tolist() == [0.0] * 2
    assert body.tolist() == [-1, -1]


def test_a_triangle_scene_refuses_mismatched_body_ids():
    with pytest.raises(ValueError, match="12 triangles but 3 body ids"):
        TriangleScene(box_triangles([0, 0, 0], [1, 1, 1]), [0, 1, 2])


# --- range model ------------------------------------------------------------------------------
def test_beams_read_at_once_read_as_one_at_a_time_with_the_same_draws():
    """Six beams in one call: a plane at 5 cm, one past max_range, one too close, one
    mostly past an edge (nan), one dark and tilted, one at 12 cm; each the reading of its own call
    from the same generator state, noise draws in row order."""
    weights, _, _, _ = beam(MODEL, 0.05)
    n = len(weights)
    half = np.where(np.arange(n) < 1, 0.08, np.inf)            # the axis ray alone: 16 %
    rows = [np.full(n, 0.05), np.full(n, 0.5), np.full(n, 0.005), half,
            np.full(n, 0.07), np.linspace(0.118, 0.122, n)]
    cos = np.ones((6, n))
    cos[4] = 0.5
    refl = np.ones((6, n))
    refl[4] = 0.3
    together = make_readings(MODEL, weights, rows, cos, refl, np.random.default_rng(7))
    draws = np.random.default_rng(7)
    alone = [make_reading(MODEL, weights, d, c, r, draws) for d, c, r in zip(rows, cos, refl,
                                                                             strict=True)]
    assert len(together) == 6
    for a, b in zip(together, alone, strict=True):
        np.testing.assert_allclose([a.range, a.variance, a.returned_fraction],
                                   [b.range, b.variance, b.returned_fraction], rtol=1e-12)
    assert together[1].range == np.inf and together[2].range == -np.inf
    assert np.isnan(together[3].range)
    assert 0.04 < together[0].range < 0.06 and 0.11 < together[5].range < 0.13


def test_cone_has_unit_rays_within_half_the_field_of_view():
    directions, weights = cone_rays(np.radians(6), 2)
    assert len(directions) == 1 + 6 + 12
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    angles = np.arccos(directions[:, 0])
    assert angles.max() == pytest.approx(np.radians(3))
    np.testing.assert_allclose(directions.mean(axis=0)[1:], 0.0, atol=1e-12)  # symmetric
    assert weights[0] == 1.0 and weights.min() == pytest.approx(np.exp(-2))


def test_cone_rings_are_staggered_around_the_axis():
    # A 6 deg cone with 2 rings: ring 1, 6 rays at 1.5 deg off the axis, azimuths 0, 60, ...
    # 300 deg, profile exp(-2 (1/2)^2); ring 2, 12 rays at 3 deg turned by half their
    # spacing, 15, 45, ... 345 deg, profile exp(-2).
    directions, weights = cone_rays(np.radians(6), 2)
    np.testing.assert_array_equal(directions[0], [1.0, 0.0, 0.0])
    off_axis = np.degrees(np.arctan2(np.hypot(directions[:, 1], directions[:, 2]),
                                     directions[:, 0]))
    np.testing.assert_allclose(off_axis[1:7], 1.5)
    np.testing.assert_allclose(off_axis[7:], 3.0)
    azimuth = np.degrees(np.arctan2(directions[:, 2], directions[:, 1])) % 360
    np.testing.assert_allclose(np.sort(azimuth[1:7]), np.arange(0, 360, 60), atol=1e-9)
    np.testing.assert_allclose(np.sort(azimuth[7:]), np.arange(15, 360, 30), atol=1e-9)
    np.testing.assert_allclose(weights, [1.0] + [np.exp(-0.5)] * 6 + [np.exp(-2.0)] * 12)


def test_a_plane_at_a_known_distance_reads_that_distance(rng):
    for d in (0.03, 0.1, 0.25):
        assert make_reading(QUIET, *beam(QUIET, d), rng).range == pytest.approx(d)
        noisy = make_reading(MODEL, *beam(MODEL, d), rng)   # reports its nominal variance
        assert noisy.variance == pytest.approx(MODEL.nominal_std(noisy.range) ** 2)


def test_rep_117_too_close_no_return_and_partial_spot(rng):
    # Readings that are not distances report no variance.
    assert make_reading(QUIET, *beam(QUIET, 0.01), rng) == Reading(-np.inf, 0.0, 1.0)
    assert make_reading(QUIET, *beam(QUIET, np.inf), rng) == Reading(np.inf, 0.0, 0.0)
    # Past max_range: no ray returns.
    assert make_reading(QUIET, *beam(QUIET, 0.35), rng) == Reading(np.inf, 0.0, 0.0)
    weights, d, cos, refl = beam(QUIET, 0.1)
    d[1:] = np.inf                              # only the axis ray returns: a partial spot
    reading = make_reading(QUIET, weights, d, cos, refl, rng)
    assert np.isnan(reading.range) and reading.variance == 0.0
    assert reading.returned_fraction == pytest.approx(1.0 / weights.sum())   # axis weight 1
    assert reading.returned_fraction < QUIET.partial_return
    d[1:10] = 0.1                               # over half the beam's weight: a reading
    assert make_reading(QUIET, weights, d, cos, refl, rng).range == pytest.approx(0.1)


# Beams of four rays of equal weight, so that their means are exact in binary.
FOUR = np.ones(4)


def four_rays(model, rng, distances, reflectance=(1.0, 1.0, 1.0, 1.0)):
    return make_reading(model, FOUR, np.asarray(distances, float), np.ones(4),
                        np.asarray(reflectance, float), rng)


def test_a_plane_exactly_at_an_end_of_the_range_reads_that_end(rng):
    for d in (QUIET.min_range, QUIET.max_range):            # 0.02 m, 0.3 m
        assert four_rays(QUIET, rng, [d] * 4) == Reading(d, 0.0, 1.0)
    # The cell's own 19-ray beam too, whose weights do not sum exactly in binary.
    for d in (QUIET.min_range, QUIET.max_range, 0.1):
        assert make_reading(QUIET, *beam(QUIET, d), rng) == Reading(d, 0.0, 1.0)


def test_a_ray_returns_up_to_max_range_and_the_detection_threshold_inclusive(rng):
    assert (QUIET.max_range, QUIET.detection_threshold) == (0.3, 1.0)   # config/cell.yaml
    # Two rays at 0.1 m; the others exactly at max_range (signal 1 (0.3/0.3)^2 = 1) ...
    assert four_rays(QUIET, rng, [0.1, 0.1, 0.3, 0.3]).returned_fraction == 1.0
    # ... or at 0.15 m on reflectance 0.25 (0.25 (0.3/0.15)^2 = 1): all return.
    at_threshold = four_rays(QUIET, rng, [0.1, 0.1, 0.15, 0.15], [1, 1, 0.25, 0.25])
    assert at_threshold.returned_fraction == 1.0
    # Just past either limit they do not: half the beam returns, and reads 0.1 m.
    past = four_rays(QUIET, rng, [0.1, 0.1, 0.3 + 1e-9, 0.3 + 1e-9])
    assert past.returned_fraction == 0.5 and past.range == pytest.approx(0.1)
    dim = four_rays(QUIET, rng, [0.1, 0.1, 0.15, 0.15], [1, 1, 0.2499, 0.2499])
    assert dim.returned_fraction == 0.5 and dim.range == pytest.approx(0.1)


def test_a_hit_at_distance_zero_is_no_return(rng):
    # pybullet's hit fraction 0 (the ray starts on a surface) gives distance 0: not a return,
    # and the three other rays make the reading.
    reading = four_rays(QUIET, rng, [0.0, 0.1, 0.1, 0.1])
    assert reading.returned_fraction == 0.75 and reading.range == pytest.approx(0.1)


def test_a_beam_returning_exactly_partial_return_of_its_weight_reads(rng):
    half = dataclasses.replace(QUIET, partial_return=0.5)
    assert four_rays(half, rng, [0.1, 0.1, np.inf, np.inf]).range == pytest.approx(0.1)
    quarter = four_rays(half, rng, [0.1, np.inf, np.inf, np.inf])
    assert np.isnan(quarter.range) and quarter.returned_fraction == 0.25


def test_the_reading_is_the_intensity_weighted_mean_of_the_returning_rays(rng):
    # Two rays of profile weight 1: 0.1 m on reflectance 0.5 and 0.2 m on reflectance 1, with
    # intensities w r cos / d^2 = 50 and 25: (50 * 0.1 + 25 * 0.2) / 75 = 2/15 m.
    reading = make_reading(QUIET, np.ones(2), np.array([0.1, 0.2]), np.ones(2),
                           np.array([0.5, 1.0]), rng)
    assert reading.range == pytest.approx(2 / 15, rel=1e-12)
    # Profile weight 3 on the near ray: (150 * 0.1 + 25 * 0.2) / 175 = 4/35 m.
    reading = make_reading(QUIET, np.array([3.0, 1.0]), np.array([0.1, 0.2]), np.ones(2),
                           np.array([0.5, 1.0]), rng)
    assert reading.range == pytest.approx(4 / 35, rel=1e-12)


def test_a_reading_past_max_range_is_no_return_though_the_rays_return(rng):
    # An intensity sensor (bias 1) with a lower threshold sees a plane at 0.25 m of reflectance
    # 0.5 (0.5 (0.3/0.25)^2 = 0.72 >= 0.5) but reads it at 0.25 / sqrt(0.5) = 0.354 m.
    model = dataclasses.replace(QUIET, intensity_bias=1.0, detection_threshold=0.5)
    assert make_reading(model, *beam(model, 0.25, reflectance=0.5), rng) \
        == Reading(np.inf, 0.0, 1.0)


def test_a_noiseless_sensor_draws_no_random_numbers(rng):
    # The six sensors share one generator: a quiet one must not shift the others' noise.
    state = rng.bit_generator.state
    assert make_reading(QUIET, *beam(QUIET, 0.1), rng).range == pytest.approx(0.1)
    assert rng.bit_generator.state == state


def test_dark_and_tilted_surfaces_are_seen_less_far(rng):
    # Detection: reflectance cos(incidence) (max_range / d)^2 >= threshold.
    far = 0.2
    assert np.isfinite(make_reading(QUIET, *beam(QUIET, far, reflectance=1.0), rng).range)
    limit = QUIET.max_range * np.sqrt(0.35 / QUIET.detection_threshold)
    assert make_reading(QUIET, *beam(QUIET, limit * 0.98, reflectance=0.35), rng).range \
        == pytest.approx(limit * 0.98)
    assert make_reading(QUIET, *beam(QUIET, limit * 1.02, reflectance=0.35), rng).range \
        == np.inf
    assert make_reading(QUIET, *beam(QUIET, far, cos=0.3), rng).range == np.inf


def test_intensity_bias_reads_darker_surfaces_farther(rng):
    intensity = dataclasses.replace(QUIET, intensity_bias=1.0)
    bright = make_reading(intensity, *beam(intensity, 0.1, reflectance=1.0), rng).range
    dark = make_reading(intensity, *beam(intensity, 0.1, reflectance=0.5), rng).range
    assert bright == pytest.approx(0.1)
    assert dark == pytest.approx(0.1 / np.sqrt(0.5))


def test_noise_has_the_modelled_spread_growing_with_distance_and_darkness(rng):
    for d, refl in ((0.05, 1.0), (0.15, 1.0), (0.05, 0.5)):
        samples = np.array([make_reading(MODEL, *beam(MODEL, d, reflectance=refl), rng).range
                            for _ in range(4000)])
        expected = MODEL.nominal_std(d) / np.sqrt(refl)
        assert samples.mean() == pytest.approx(d, abs=4 * expected / np.sqrt(4000))
        assert samples.std() == pytest.approx(expected, rel=0.06)


# --- controller response ------------------------------------------------------------------------
def test_command_hold_counts_a_stale_command_as_zero():
    hold = rc.CommandHold(timeout=0.1)
    np.testing.assert_array_equal(hold.value(0.0), np.zeros(6))
    hold.set([0, 0, 0.01, 0, 0, 0], now=1.0)
    assert hold.value(1.1)[2] == 0.01
    np.testing.assert_array_equal(hold.value(1.11), np.zeros(6))
    with pytest.raises(ValueError, match=r"^twist has a component that is not finite: "):
        hold.set([0, 0, np.nan, 0, 0, 0], now=2.0)
    with pytest.raises(ValueError, match=r"^twist must have 6 components, got shape \(3,\)$"):
        hold.set([0, 0, 1], now=2.0)


def test_command_hold_freshness_at_its_edges():
    hold = rc.CommandHold(timeout=0.5)
    assert not hold.fresh(0.0)                              # no command yet
    hold.set([0, 0, 0.01, 0, 0, 0], now=0.0)
    # An age of exactly the timeout is fresh, with 1e-9 s of slack for rounded stamps.
    assert hold.fresh(0.5) and hold.fresh(0.5 + 1e-9)
    assert not hold.fresh(0.5 + 2e-9)
    hold.clear()
    assert not hold.fresh(0.0)
    np.testing.assert_array_equal(hold.value(0.0), np.zeros(6))
    # A hold that never times out still gives zero before its first command.
    np.testing.assert_array_equal(rc.CommandHold(timeout=np.inf).value(0.0), np.zeros(6))


def test_servo_response_delays_by_whole_samples_and_lags_first_order():
    servo = rc.ServoResponse(delay_samples=3, lag=0.0, period=0.01)
    step = np.array([1.0, 0, 0, 0, 0, 0])
    out = [servo.step(step)[0] for _ in range(6)]
    assert out == [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    lagged = rc.ServoResponse(delay_samples=0, lag=0.05, period=0.01)
    out = np.array([lagged.step(step)[0] for _ in range(5)])
    np.testing.assert_allclose(out[-1], 1 - np.exp(-5 * 0.01 / 0.05))  # 63 % at one tau
    lagged.reset()
    assert lagged.step(np.zeros(6))[0] == 0.0


def test_a_decaying_lag_comes_to_rest_once_under_settled():
    servo = rc.ServoResponse(delay_samples=0, lag=0.05, period=0.01)   # pole p = exp(-0.2)
    for _ in range(300):
        start = servo.step(np.ones(6))[0]
    assert start == pytest.approx(1.0)
    # With no command the output decays as p^k: p^80 = 1.1e-7 is still above SETTLED = 1e-7,
    # p^81 = 9.2e-8 is under it, and the robot is at rest.
    out = np.array([servo.step(np.zeros(6))[0] for _ in range(81)])
    np.testing.assert_allclose(out[:80], start * np.exp(-0.2 * np.arange(1, 81)), rtol=1e-9)
    assert out[80] == 0.0


def test_settled_is_strict_and_only_applies_with_no_command():
    # Pole exactly 1/2 (lag = period / ln 2): from a command of 4 SETTLED the output is 2 SETTLED,
    # then exactly SETTLED, which is not under it, then zero.
    servo = rc.ServoResponse(delay_samples=0, lag=0.01 / np.log(2), period=0.01)
    assert servo.pole == 0.5
    command = np.r_[4 * rc.SETTLED, np.zeros(5)]
    assert [servo.step(c)[0] for c in (command, np.zeros(6), np.zeros(6))] \
        == [2 * rc.SETTLED, rc.SETTLED, 0.0]
    # A command under SETTLED is no decaying output: it acts.
    tiny = np.r_[0.5 * rc.SETTLED, np.zeros(5)]
    assert rc.ServoResponse(delay_samples=0, lag=0.0, period=0.01).step(tiny)[0] \
        == 0.5 * rc.SETTLED


# --- resolved rate ------------------------------------------------------------------------------
def resolved_rate(**changes):
    limits = rc.MotionLimits(max_joint_velocity=np.full(6, 2.0),
                             max_joint_acceleration=np.full(6, 1e3), **changes)
    return rc.ResolvedRate(limits, 0.01, CELL.gripper.tool_in_flange)


START = load_scene(load_models(), SCENE_FILE).initial_joints


def test_a_constant_twist_moves_the_tool_along_it_in_the_tool_frame():
    motion = resolved_rate()
    q, qdot = START.copy(), np.zeros(6)
    before = puma560.forward_kinematics(q, motion.tool_in_flange)
    twist = np.array([0.01, -0.02, 0.03, 0.0, 0.0, 0.05])
    for _ in range(100):  # 1 s
        step = motion.step(q, qdot, twist)
        q, qdot = step.q, step.qdot
        assert step.outcome == rc.MOVING
    after = puma560.forward_kinematics(q, motion.tool_in_flange)
    # In the start frame the path is a helix: the chord after 1 s at w = 0.05 rad/s about z
    # is the integral of Rz(w t) v. The damped least squares (lambda 0.02) and the Euler
    # steps leave the robot within 0.1 mm of it, and within 0.1 mrad of the turn.
    w, vx, vy, vz = twist[5], *twist[:3]
    s, c = np.sin(w), np.cos(w)
    helix = [(vx * s - vy * (1 - c)) / w, (vx * (1 - c) + vy * s) / w, vz]
    moved = before[:3, :3].T @ (after[:3, 3] - before[:3, 3])
    np.testing.assert_allclose(moved, helix, atol=1e-4)
    turned = np.arctan2(after[:3, 0] @ before[:3, 1], after[:3, 0] @ before[:3, 0])
    assert turned == pytest.approx(0.05, abs=1e-4)


def test_damping_slows_but_never_reverses_motion_near_the_wrist_singularity():
    # Joint 5 at 0.02 rad from the wrist singularity (joints 4 and 6 almost aligned): the
    # Jacobian's smallest singular value s (about 0.009) is under the damping lambda = 0.02.
    # Damped least squares makes a twist along that direction u by s^2 / (s^2 + lambda^2),
    # about 0.16 of it, and never backwards.
    motion = resolved_rate()
    q = START.copy()
    q[4] = 0.02
    jac, tool = puma560.jacobian(q, motion.tool_in_flange)
    u, s, _ = np.linalg.svd(jac)
    weakest, sigma, lam = u[:, -1], s[-1], motion.limits.damping
    rot = tool[:3, :3]
    twist_tool = 0.01 * np.concatenate([rot.T @ weakest[:3], rot.T @ weakest[3:]])
    qdot, condition = motion.joint_velocity(q, twist_tool)
    followed = weakest @ (jac @ qdot) / 0.01
    # rel 1e-9: the damped system's condition number is about 1e4, so rounding stays ~1e-12.
    assert followed == pytest.approx(sigma**2 / (sigma**2 + lam**2), rel=1e-9)
    assert 0.1 < followed < 0.2
    assert condition == pytest.approx(s[0] / s[-1], rel=1e-9)
    assert motion.condition(q) == condition


def test_joint_velocity_and_acceleration_limits_hold():
    limits = rc.MotionLimits(max_joint_velocity=np.full(6, 0.2),
                             max_joint_acceleration=np.full(6, 1.0))
    motion = rc.ResolvedRate(limits, 0.01, CELL.gripper.tool_in_flange)
    q, qdot = START.copy(), np.zeros(6)
    for _ in range(50):
        step = motion.step(q, qdot, [0.3, 0, 0, 0, 0, 0])
        assert np.all(np.abs(step.qdot) <= 0.2 + 1e-12)
        assert np.all(np.abs(step.qdot - qdot) <= 1.0 * 0.01 + 1e-12)
        q, qdot = step.q, step.qdot


def test_a_joint_stops_at_its_limit_and_may_move_back():
    motion = resolved_rate()
    q = START.copy()
    q[5] = puma560.JOINT_UPPER[5] - np.radians(1.05)    # just inside the 1 deg margin
    # Turning about the tool z is mostly joint 6.
    step = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, 2.0])
    direction = np.sign(motion.joint_velocity(q, np.array([0, 0, 0, 0, 0, 2.0]))[0][5])
    if direction < 0:  # the wrist's sign convention: push the other way
        step = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, -2.0])
    assert step.outcome == rc.JOINT_LIMIT
    assert "puma_joint_6 would pass its limit" in step.detail
    np.testing.assert_array_equal(step.q, q)
    np.testing.assert_array_equal(step.qdot, np.zeros(6))
    back = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, -2.0 * direction])
    assert back.outcome == rc.MOVING and abs(back.q[5]) < abs(q[5])


def test_motion_slows_then_stops_towards_the_stretched_arm_singularity():
    motion = resolved_rate()
    q, qdot = START.copy(), np.zeros(6)
    outcomes, conditions = [], []
    for _ in range(3000):  # reach out along world x (tool -x) until the arm is stretched
        step = motion.step(q, qdot, [-0.2, 0, 0, 0, 0, 0])
        outcomes.append(step.outcome)
        conditions.append(step.condition)
        q, qdot = step.q, step.qdot
        if step.outcome == rc.SINGULARITY:
            break
    assert rc.SLOWED in outcomes
    assert outcomes[-1] == rc.SINGULARITY
    assert "hard stop" in motion.step(q, qdot, [-0.2, 0, 0, 0, 0, 0]).detail
    lim = motion.limits
    span = lim.hard_stop_singularity_threshold - lim.lower_singularity_threshold
    assert conditions[-1] >= lim.hard_stop_singularity_threshold - rc.MIN_VELOCITY_SCALE * span
    away = motion.step(q, np.zeros(6), [0.2, 0, 0, 0, 0, 0])   # back out: allowed
    assert away.outcome in (rc.MOVING, rc.SLOWED) and np.any(away.qdot)


def test_positioning_error_is_stationary_with_the_configured_spread(rng):
    std = np.array([1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3])
    error = rc.PositioningError(std, correlation_time=0.05, period=0.01, rng=rng)
    draws = np.array([error.step() for _ in range(20000)])
    np.testing.assert_allclose(draws.std(axis=0), std, rtol=0.06)
    lag1 = np.mean(draws[1:, 0] * draws[:-1, 0]) / draws[:, 0].var()
    assert lag1 == pytest.approx(np.exp(-0.01 / 0.05), abs=0.03)


def test_perturb_composes_a_small_differential_location_in_the_frames_own_axes():
    pose = puma560.forward_kinematics(START, CELL.gripper.tool_in_flange)
    moved = rc.perturb(pose, np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(moved[:3, 3], pose[:3, 3] + 0.01 * pose[:3, 2])
    turned = rc.perturb(pose, np.array([0, 0, 0, 0, 0, 0.1]))
    np.testing.assert_allclose(turned[:3, 0] @ pose[:3, 1], np.sin(0.1))


# --- scenes and vision --------------------------------------------------------------------------
def test_the_default_scene_loads_with_its_objects_on_the_table():
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    assert len(scene.objects) == 3
    for obj in scene.objects:
        assert scene.table.contains(obj.footprint(library))
        assert obj.pose[2, 3] == scene.table.height


@pytest.mark.parametrize(("old", "new", "message"), [
    ("model: box,", "model: cube,", r"objects\[0\].model: unknown value 'cube'"),
    ("x: 0.62, y: -0.05", "x: 0.92, y: -0.05", r"objects\[0\]: .*not wholly on the table"),
    ("x: 0.72, y: 0.16", "x: 0.63, y: -0.04", r"objects\[1\]: the object overlaps 'box_1'"),
    ("deg(35.93)", "deg(-50)",          # past the lower limit, which is not -225 deg
     "initial_joints: joint 2 at -50.0 deg is outside its limits, -45 to 225 deg"),
    ("name: wedge_1", "name: box_1", r"objects\[1\].name: a second object"),
    ("  height: 0.20", "  hieght: 0.20", r"table.height: missing"),
    ("yaw: deg(20)", "yaw: twenty", r"objects\[0\].yaw: expected a number"),
])
def test_bad_scene_files_are_refused_naming_the_file_and_problem(tmp_path, old, new, message):
    path = edited_copy(SCENE_FILE, tmp_path, old, new)
    with pytest.raises(ConfigError, match=message) as error:
        load_scene(load_models(), path)
    assert str(error.value).startswith(str(path))


def test_polygon_overlap_sees_crossing_and_containment():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert polygons_overlap(square, square + 0.5)
    assert polygons_overlap(square, square * 0.2 + 0.4)      # one inside the other
    assert not polygons_overlap(square, square + [1.5, 0])


def test_footprints_carry_centroid_and_folded_yaw_with_noise(rng):
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    obj = scene.objects[2]                                  # the L block: centroid offset
    prints = [footprint_of(0, obj, library, scene.vision, rng) for _ in range(2000)]
    xy = np.array([[f.x, f.y] for f in prints])
    centre = obj.pose[:2, :2] @ library[obj.model].footprint_origin + obj.pose[:2, 3]
    np.testing.assert_allclose(xy.mean(axis=0), centre, atol=4e-4)
    np.testing.assert_allclose(xy.std(axis=0), scene.vision.position_std, rtol=0.08)
    yaws = np.array([f.yaw for f in prints])
    assert np.all((yaws > -np.pi / 2) & (yaws <= np.pi / 2))
    assert np.mean(yaws) == pytest.approx(fold_half_turn(obj.yaw), abs=3e-3)
    # The middle of its length from its centroid, along the axis reported: the L's
    # centroid is off its middle; measured with size_std / 2 (bounds: 4 standard errors
    # of 2000 draws for the mean, 8 % for the standard deviation).
    model = library[obj.model]
    base = model.base_outline
    off = obj.pose[:2, :2] @ ((base.max(axis=0) + base.min(axis=0)) / 2
                              - model.footprint_origin)
    middles = np.array([f.middle for f in prints])
    expected = np.array([off @ [np.cos(f.yaw), np.sin(f.yaw)] for f in prints])
    assert abs(off @ [np.cos(obj.yaw), np.sin(obj.yaw)]) > 0.005
    half = scene.vision.size_std / 2
    assert abs(np.mean(middles - expected)) < 4 * half / np.sqrt(len(prints))
    assert np.std(middles - expected) == pytest.approx(half, rel=0.08)
    assert fold_half_turn(np.radians(170)) == pytest.approx(np.radians(-10))
    assert fold_half_turn(np.pi / 2) == pytest.approx(np.pi / 2)
    assert fold_half_turn(-np.pi / 2) == pytest.approx(np.pi / 2)


def test_a_footprints_middle_is_where_its_outline_s_extents_meet_along_its_axis():
    """An L block turned 100 deg (its yaw folded to -80 deg: the axis the other way),
    seen without noise: the middle lies from the centroid where the middle of the
    outline's extent along the reported axis does (shapely's centroid and the outline's
    corners, in world), about 7 mm for the L, and with the sign of that axis."""
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    quiet = dataclasses.replace(scene.vision, position_std=0.0, yaw_std=0.0, size_std=0.0)
    obj = _placed("l_block", 0.6, 0.0, np.radians(100.0))
    seen = footprint_of(0, obj, library, quiet, np.random.default_rng(0))
    assert seen.yaw == pytest.approx(np.radians(-80.0))
    outline = shapely.Polygon(obj.footprint(library))
    u = np.array([np.cos(seen.yaw), np.sin(seen.yaw)])
    along = np.asarray(outline.exterior.coords) @ u
    centroid = np.array([outline.centroid.x, outline.centroid.y]) @ u
    expected = (along.max() + along.min()) / 2 - centroid
    assert abs(expected) > 0.005
    assert seen.middle == pytest.approx(expected, abs=1e-9)


def _placed(model: str, x: float, y: float, yaw: float) -> SceneObject:
    return SceneObject(f"{model}_{x}", model, x, y, yaw, 1.0, object_pose(x, y, yaw, 0.2))


def test_objects_closer_than_the_resolution_are_one_blob_through_each_other():
    """Blobs are the groups whose outlines come nearer than the resolution, directly or
    through a third; a gap of the resolution or more keeps two apart."""
    square = np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    outlines = [square, square + [0.105, 0], square + [0.5, 0], square + [0.211, 0],
                square + [0.65, 0]]
    assert blobs(outlines, 0.01) == [[0, 1, 3], [2], [4]]
    assert blobs(outlines, 0.004) == [[0], [1], [2], [3], [4]]     # gaps of 5 and 6 mm
    assert blobs(outlines, 0.06) == [[0, 1, 3], [2, 4]]
    # The one between listed last: the two outer ones joined through it.
    assert blobs([square, square + [0.211, 0], square + [0.105, 0]], 0.01) == [[0, 1, 2]]
    gap = shapely.distance(shapely.Polygon(square), shapely.Polygon(square + [0.105, 0]))
    assert blobs([square, square + [0.105, 0]], gap) == [[0], [1]]   # not nearer: apart


def test_the_area_moments_of_a_rectangle_are_its_textbook_values_in_either_orientation():
    a, b = 0.3, 0.1
    rect = np.array([[0, 0], [a, 0], [a, b], [0, b]]) + [1.0, 2.0]
    for outline in (rect, rect[::-1]):
        area, centre, second = area_moments(outline)
        assert area == pytest.approx(a * b)
        np.testing.assert_allclose(centre, [1.0 + a / 2, 2.0 + b / 2])
        np.testing.assert_allclose(second, np.diag([b * a**3, a * b**3]) / 12.0, atol=1e-12)


def test_two_touching_boxes_are_one_footprint_of_their_union():
    """Two boxes end to end (touching, turned 30 deg): one blob whose centroid is their
    midpoint, whose axis is theirs, twice as long, as wide, twice the area; another box
    well apart is a footprint of its own, as footprint_of gives it."""
    library = load_models()
    box = library["box"]
    length, width = box.footprint_size
    yaw = np.radians(30.0)
    along = np.array([np.cos(yaw), np.sin(yaw)])
    first = _placed("box", 0.6, 0.0, yaw)
    centre0 = first.pose[:2, :2] @ box.footprint_origin + first.pose[:2, 3]
    x1, y1 = first.pose[:2, 3] + along * length
    second = _placed("box", float(x1), float(y1), yaw)
    third = _placed("box", 0.6, -0.2 - width, 0.0)
    centre, axis, long, wide, area, middle = union_shape([first.footprint(library),
                                                          second.footprint(library)])
    np.testing.assert_allclose(centre, centre0 + along * length / 2, atol=1e-9)
    np.testing.assert_allclose(middle, 0.0, atol=1e-9)        # two alike: their midpoint
    assert axis == pytest.approx(yaw) and long == pytest.approx(2 * length)
    assert wide == pytest.approx(width) and area == pytest.approx(2 * box.footprint_area)
    scene = load_scene(library, SCENE_FILE)
    quiet = dataclasses.replace(scene.vision, position_std=0.0, yaw_std=0.0, size_std=0.0)
    prints = footprints_of([first, second, third], library, quiet,
                           np.random.default_rng(1))
    assert [f.id for f in prints] == [0, 1]
    assert (prints[0].x, prints[0].y) == pytest.approx(tuple(centre))
    assert (prints[0].yaw, prints[0].length, prints[0].width, prints[0].area) == (
        pytest.approx(yaw), pytest.approx(2 * length), pytest.approx(width),
        pytest.approx(2 * box.footprint_area))
    alone = footprint_of(1, third, library, quiet, np.random.default_rng(1))
    assert (prints[1].x, prints[1].y, prints[1].length) == pytest.approx(
        (alone.x, alone.y, alone.length))


def test_a_union_s_axis_centroid_and_area_weigh_each_part_by_its_area():
    """Two rectangles side by side across their width make a blob longer across: its axis
    turns a quarter from theirs; a small one beside a large one pulls the centroid by
    its share of the area, not halfway; a ring of four bars leaves its hole out."""
    def rect(x0, y0, dx, dy):
        return np.array([[x0, y0], [x0 + dx, y0], [x0 + dx, y0 + dy], [x0, y0 + dy]])

    _, axis, long, wide, area, _ = union_shape([rect(0, 0, 0.10, 0.06), rect(0, 0.06, 0.10, 0.06)])
    assert axis == pytest.approx(np.pi / 2) and long == pytest.approx(0.12)
    assert wide == pytest.approx(0.10) and area == pytest.approx(0.012)
    centre, *_ = union_shape([rect(0, 0, 0.3, 0.1), rect(0.3, 0, 0.1, 0.1)])
    assert centre == pytest.approx([(0.03 * 0.15 + 0.01 * 0.35) / 0.04, 0.05])
    # A narrower one at the end: the centroid nearer the larger, the extents' middle not.
    centre, axis, *_, middle = union_shape([rect(0, 0, 0.3, 0.1), rect(0.3, 0.025, 0.1, 0.05)])
    assert axis == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(centre + middle, [0.2, 0.05], atol=1e-12)
    assert centre[0] == pytest.approx((0.03 * 0.15 + 0.005 * 0.35) / 0.035)
    bars = [rect(0, 0, 0.4, 0.05), rect(0, 0.25, 0.4, 0.05), rect(0, 0, 0.05, 0.3),
            rect(0.35, 0, 0.05, 0.3)]
    centre, axis, long, wide, area, _ = union_shape(bars)
    assert area == pytest.approx(0.12 - 0.06) and centre == pytest.approx([0.2, 0.15])
    assert axis == pytest.approx(0.0, abs=1e-9)
    assert long == pytest.approx(0.4) and wide == pytest.approx(0.3)


def test_a_lone_object_draws_the_footprint_it_always_did():
    """footprints_of on objects apart: the same draws, in the same order, as
    footprint_of object by object (the seeds of every figure keep their scenes)."""
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    merged = footprints_of(scene.objects, library, scene.vision, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    each = [footprint_of(i, o, library, scene.vision, rng) for i, o in enumerate(scene.objects)]
    assert [(f.id, f.x, f.y, f.yaw, f.length, f.area) for f in merged] == [
        (f.id, f.x, f.y, f.yaw, f.length, f.area) for f in each]


def test_the_motion_stops_once_the_corrections_that_came_go_stale():
    """A nominal twist alone moves the robot (no controller ever corrected it); once a
    controller's corrections came and went stale (command_timeout), the nominal twist is
    dropped too: the motion stops with its correction, within the timeout and the
    plant's delay and lag."""
    sim = make_sim()
    try:
        down = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
        for _ in range(20):
            sim.command("nominal", down)
            moving = sim.step()
        assert np.any(moving.applied)
        sim.command("correction", np.zeros(6))       # a controller, then silence
        timeout = sim.config.command_timeout
        steps = int(round(timeout / sim.config.period)) + 1
        for _ in range(steps):
            sim.command("nominal", down)
            assert np.any(sim.step().applied)         # fresh: the motion goes on
        stopped_at = None          # below 1 mm/s: the lag decays the twist, never to 0
        states = []
        for k in range(100):
            sim.command("nominal", down)
            step = sim.step()
            states.append((step.state, step.detail))
            if np.linalg.norm(step.applied[:3]) < 1e-3:
                stopped_at = k
                break
        assert stopped_at is not None
        assert (stopped_at + 1) * sim.config.period < 0.15
        assert states[0] == (rc_states.BAD_COMMAND, "correction older than 0.1 s: the "
                             "nominal twist dropped, robot stopped (the compliance "
                             "controller is silent)")
        # No controller left (the node sees none in the graph): the nominal alone again.
        sim.forget_corrections()
        for _ in range(10):
            sim.command("nominal", down)
            moving = sim.step()
        assert np.linalg.norm(moving.applied[:3]) > 0.01
    finally:
        sim.close()


def test_an_object_moved_is_where_the_contacts_the_sensors_and_the_vision_find_it():
    """move_object puts the body, the rays' triangles and the footprint 2 cm over: a
    beam that met the box's edge region reads it farther or nearer, and the vision's
    footprint follows (a placement seen anew)."""
    sim = make_sim()
    try:
        box = next(o for o in sim.scene.objects if o.name == "box_1")
        before = sim.footprints()
        pose_before = sim.world.object_pose("box_1")
        sim.move_object("box_1", box.x + 0.02, box.y, box.yaw)
        np.testing.assert_allclose(sim.world.object_pose("box_1")[:3, 3],
                                   pose_before[:3, 3] + [0.02, 0.0, 0.0], atol=1e-9)
        moved = next(o for o in sim.scene.objects if o.name == "box_1")
        assert moved.x == pytest.approx(box.x + 0.02) and moved.pose[0, 3] == pytest.approx(
            box.pose[0, 3] + 0.02)
        # The rays see the moved surface: a ray down 1 cm inside the box's -x side as it
        # stood meets the table now, the box's height lower.
        outline = shapely.Polygon(box.footprint(sim.library))
        cy = outline.centroid.y
        left = shapely.LineString([(-2.0, cy), (2.0, cy)]).intersection(outline).bounds[0]
        origin = np.array([[left + 0.01, cy, 0.5]])
        down = np.array([[0.0, 0.0, -1.0]])
        hit, *_ = sim.world.cast(origin, down, 1.0)
        height = sim.library["box"].height
        assert hit[0] == pytest.approx(0.5 - sim.scene.table.height, abs=1e-6)
        sim.move_object("box_1", box.x, box.y, box.yaw)          # back: the top again
        hit, *_ = sim.world.cast(origin, down, 1.0)
        assert hit[0] == pytest.approx(0.5 - sim.scene.table.height - height, abs=1e-6)
        sim.move_object("box_1", box.x + 0.02, box.y, box.yaw)
        after = sim.footprints()
        shifted = [a.x - b.x for a, b in zip(after, before, strict=True)]
        assert max(shifted) > 0.01
        with pytest.raises(ValueError, match="no object 'nosuch'"):
            sim.move_object("nosuch", 0.0, 0.0, 0.0)
    finally:
        sim.close()
