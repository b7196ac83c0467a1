"""Several objects on the table, without ROS: the gripper's clearance from a neighbour
(april_recognition.clearance), the ways two objects explain one blob
(april_recognition.splits), one belief over the scene (april_recognition.scene): each
object of a scene recognized with no goal near the other, a feature sensed on a
neighbour given to it, a footprint no model fits, an object out of reach, a contact
that stops the scene; the scenes a study draws (april_bringup.placements) and their rows
(april_bringup.trials.scene_trial)."""

import dataclasses

import numpy as np
import pytest
import shapely
import yaml
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup import trials
from april_bringup.active import OfflineSetup, error_in_sigmas, recognize_scene_offline
from april_bringup.placements import TOUCHING_GAP, _beside, _outline, draw_scene
from april_description.config_file import share_file
from april_description.footprints import area_moments
from april_recognition import active as ac
from april_recognition import clearance as cl
from april_recognition import evidence as ev
from april_recognition import scene as scn
from april_recognition import solids as so
from april_recognition import splits as spl
from april_recognition import synthetic as syn
from april_recognition.conversions import prior_from_msg
from april_recognition.recognizer import Hypothesis
from april_recognition.sensed import SensedFeature, Support, footprint
from april_sim import scene as scenes
from april_sim import vision

THREE = share_file("april_bringup", trials.__file__, "config", "scenes", "three_objects.yaml")


@pytest.fixture(scope="module")
def setup():
    return OfflineSetup.load()


def hyp(model: str, x: float, y: float, yaw: float = 0.0, std: float = 1e-4) -> Hypothesis:
    return Hypothesis(model, np.array([x, y, 0.2, 0.0, 0.0, yaw]), np.eye(6) * std**2, (),
                      0.0, 1.0)


def scene_file(tmp_path, objects) -> str:
    data = yaml.safe_load(open(THREE))
    data.pop("draw")
    data["objects"] = objects
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def pair(library, first, x, y, yaw, second, yaw2, angle, gap) -> list:
    """Two scene objects, the second ``gap`` (m) from the first along ``angle``."""
    x2, y2 = _beside(library, second, yaw2, _outline(library, first, x, y, yaw),
                     np.array([np.cos(angle), np.sin(angle)]), gap)
    return [{"name": "a", "model": first, "x": x, "y": y, "yaw": yaw},
            {"name": "b", "model": second, "x": round(x2, 4), "y": round(y2, 4), "yaw": yaw2}]


# -- the gripper's clearance ---------------------------------------------------------------

def test_the_envelope_holds_the_gripper_at_any_turn_with_its_clearance(setup):
    """At any turn about the tool's z, the fingers at the default opening and the palm lie
    within their sections' polygons, the clearance in from each polygon's boundary; the
    fingers' section ends where the palm begins and the palm's starts the clearance
    ahead of it and ends the clearance past the flange."""
    g = setup.cell.gripper
    e = cl.Envelope.of(g, 0.01)
    fingers, palm = e.sections
    assert (fingers.near, fingers.far) == (-0.01, g.finger_length)
    assert (palm.near, palm.far) == (pytest.approx(g.finger_length - 0.01),
                                     pytest.approx(g.flange_to_tool + 0.01))
    tips = np.array([[0.0, 0.0, 0.0]])
    down = np.array([[0.0, 0.0, -1.0]])          # the tool's z down, the gripper above
    polygons = [shapely.Polygon(c[0, :cl.SIDES, :2]) for c in e.corners(tips, down)]
    half = (g.opening + 2 * g.finger_thickness) / 2
    finger_corners = np.array([[a * g.finger_width / 2, b * half] for a in (-1, 1)
                               for b in (-1, 1)])
    palm_corners = np.array([[a * g.palm[0] / 2, b * g.palm[1] / 2] for a in (-1, 1)
                             for b in (-1, 1)])
    for turn in np.linspace(0.0, np.pi, 37):
        r = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        for polygon, corners in zip(polygons, (finger_corners, palm_corners), strict=True):
            inner = polygon.buffer(-0.01 + 1e-9)
            assert all(inner.covers(shapely.Point(*c)) for c in corners @ r.T)
    # Tight: the fingers' section is no wider than their turning circle allows.
    assert fingers.radius == pytest.approx(np.hypot(g.finger_width / 2, half) + 0.01)
    assert e.radius == palm.radius and e.length == palm.far


def test_a_neighbour_4_cm_beside_an_edge_bars_its_crossing_not_the_top(setup):
    """A box and, 4 cm from its +y side, a tall box: the crossing of the box's edge on that
    side would look past the edge onto the neighbour (barred); its top's spots and its
    other edges are clear; 40 cm away the neighbour bars nothing."""
    s = setup.sensable
    envelope = cl.Envelope.of(setup.cell.gripper)
    own = hyp("box", 0.6, 0.0)
    targets = s.targets["box"]
    places = sp.oplus(np.broadcast_to(own.x, (len(targets), 6)),
                      np.array([t.frame for t in targets]))
    near = so.Solid.of(setup.library["tall_box"], hyp("tall_box", 0.6, 0.16))
    far = so.Solid.of(setup.library["tall_box"], hyp("tall_box", 0.6, 0.40))
    clear = cl.clear_goals(targets, places, 0.05, envelope, s.limits, [near])
    facing = [i for i, t in enumerate(targets)
              if t.kind == sp.EDGE and places[i][1] > 0.05 and abs(
                  sp.angles_to_rotation(places[i][3:])[1, 0]) < 0.1]
    assert facing and not clear[facing].any()
    assert clear[[i for i, t in enumerate(targets) if t.kind == sp.PLANE]].all()
    assert clear.sum() == len(targets) - len(facing)
    assert cl.clear_goals(targets, places, 0.05, envelope, s.limits, [far]).all()


def test_a_ramps_low_end_beside_a_block_bars_less_than_its_high_end(setup):
    """A block and, 1 cm beyond its +x end, a ramp (9 cm high at its -x end, 3 cm at its
    +x end), goals at a 4 cm standoff (the finger tips 9 cm over the table, the ramp's
    top): the ramp's volume is in height bands (what stands above each band's bottom),
    its lowest band its whole outline, its highest a strip at the high end. With its low
    end towards the block, the block's top spots are all clear; turned a half, its high
    end towards the block, the spot nearest it is barred, as it is with its low end
    towards the block by the prism up to the ramp's top everywhere (the volume before
    the bands)."""
    s = setup.sensable
    envelope = cl.Envelope.of(setup.cell.gripper)
    own = hyp("block", 0.6, 0.0)
    tops = [t for t in s.targets["block"] if t.kind == sp.PLANE and t.feature == "face_1"]
    places = sp.oplus(np.broadcast_to(own.x, (len(tops), 6)),
                      np.array([t.frame for t in tops]))
    ramp = setup.library["ramp"]
    x = 0.6 + 0.05 + 0.01 + 0.08                 # the block's +x end, the gap, half the ramp
    low_end_near = so.Solid.of(ramp, hyp("ramp", x, 0.0, np.pi))     # its +x end at -x
    high_end_near = so.Solid.of(ramp, hyp("ramp", x, 0.0))
    bands = low_end_near.tiers
    assert len(bands) > 2 and bands[0].low == -np.inf
    assert bands[-1].high == pytest.approx(0.2 + 0.09)
    assert bands[0].core.area == pytest.approx(0.16 * 0.12, rel=1e-6)
    assert bands[-1].core.area < bands[0].core.area / 4
    assert all(a.core.area >= b.core.area - 1e-12
               for a, b in zip(bands, bands[1:], strict=False))
    low = cl.clear_goals(tops, places, 0.04, envelope, s.limits, [low_end_near])
    high = cl.clear_goals(tops, places, 0.04, envelope, s.limits, [high_end_near])
    prism = so.Solid(low_end_near.outline, low_end_near.top, low_end_near.core)
    flat = cl.clear_goals(tops, places, 0.04, envelope, s.limits, [prism])
    assert low.all() and not high.all()
    nearest = int(np.argmax(places[:, 0]))
    assert not high[nearest] and not flat[nearest]


def test_a_goal_with_the_fingers_closed_passes_nearer_a_neighbour(setup):
    """A wall 2 cm over the finger tips at the standoff, beside a block's middle spot,
    between where the fingers' section reaches closed and where it reaches at the default
    opening: the spot's goal with the fingers at the default opening is barred, the same
    goal with the fingers closed (the target's opening, as a probe asks) is clear. A goal
    at the default opening on a block 30 cm away is clear, unless the tool stands where
    the closed goal left it, beside the wall: the fingers would open there."""
    s = setup.sensable
    envelope = cl.Envelope.of(setup.cell.gripper)
    own = hyp("block", 0.6, 0.0)
    top = next(t for t in s.targets["block"] if t.kind == sp.PLANE and t.feature == "face_1"
               and t.spot == 0)
    narrow = s.limits.narrowest_span
    closed = dataclasses.replace(top, span=narrow, opening=s.limits.opening_for(narrow))
    top = dataclasses.replace(top, span=s.limits.pair_span, opening=setup.cell.gripper.opening)
    place = sp.oplus(own.x, top.frame)[None]
    wide = envelope.sections[0].radius
    tight = envelope.finger_radii([closed.opening])[0]
    assert tight < wide - 0.02
    x = place[0, 0] + (wide + tight / np.cos(np.pi / cl.SIDES)) / 2
    wall = so.Solid(shapely.box(x, -0.05, x + 0.05, 0.05), float(place[0, 2]) + 0.04 + 0.02)
    assert not cl.clear_goals([top], place, 0.04, envelope, s.limits, [wall])[0]
    assert cl.clear_goals([closed], place, 0.04, envelope, s.limits, [wall])[0]
    here = place[0, :3] + [0.0, 0.0, 0.04]         # where the closed goal leaves the tool
    away = sp.oplus(hyp("block", 0.6, -0.3).x, top.frame)[None]
    assert cl.clear_goals([top], away, 0.04, envelope, s.limits, [wall])[0]
    assert not cl.clear_goals([top], away, 0.04, envelope, s.limits, [wall], here)[0]
    assert cl.clear_goals([closed], away, 0.04, envelope, s.limits, [wall], here)[0]


def test_the_transfer_across_from_where_the_tool_is_is_kept_clear(setup):
    """A tower 0.45 m high between where the tool is and the goal: the transfer's across
    move (at the goal's transfer height, 0.38 m, or the tool's, 0.40 m) would pass
    through it (barred); from the goal's side of it, nothing is in the way (clear), and
    without knowing where the tool is only the goal's own motions are checked."""
    s = setup.sensable
    envelope = cl.Envelope.of(setup.cell.gripper)
    own = hyp("box", 0.6, -0.1)
    t = s.targets["box"][0]
    place = sp.oplus(own.x, t.frame)[None]
    tower = so.Solid(shapely.box(0.55, 0.05, 0.65, 0.10), 0.45)
    beyond = np.array([0.6, 0.3, 0.40])
    assert not cl.clear_goals([t], place, 0.05, envelope, s.limits, [tower], beyond)[0]
    this_side = np.array([0.6, -0.25, 0.40])
    assert cl.clear_goals([t], place, 0.05, envelope, s.limits, [tower], this_side)[0]
    assert cl.clear_goals([t], place, 0.05, envelope, s.limits, [tower])[0]


def test_two_hypotheses_in_one_place_are_not_compatible(setup):
    a = so.Solid.of(setup.library["box"], hyp("box", 0.6, 0.0))
    b = so.Solid.of(setup.library["block"], hyp("block", 0.62, 0.0))
    c = so.Solid.of(setup.library["block"], hyp("block", 0.6, 0.095))
    assert not a.compatible(b) and a.compatible(c) and c.compatible(a)


# -- the ways two objects explain a blob ---------------------------------------------------

def test_a_touching_pairs_blob_is_explained_by_its_two_models_where_they_stand(setup,
                                                                              tmp_path):
    """A box and a block 4 mm apart side by side: one blob, no model alone fits it, and
    among the ways two footprints explain it, one has the box's and the block's footprint
    classes each within 1 cm of where they stand."""
    lib = setup.library
    objects = pair(lib, "box", 0.62, -0.05, 0.0, "block", 0.0, np.pi / 2, 0.004)
    footprints = [o.footprint(lib) for o in scenes.load_scene(
        lib, scene_file(tmp_path, objects)).objects]
    blob, = vision.blobs(footprints, 0.01)
    assert len(blob) == 2
    union = vision.merged_footprint(0, footprints, scenes.Vision(2.0, 0.005, np.radians(2)),
                                    np.random.default_rng(1))
    prior = prior_from_msg(union)
    assert not setup.recognizer.recognize([], prior, Support(0.2)).hypotheses
    classes = spl.footprint_classes([lib[n] for n in lib.names()])
    ways = spl.splits(prior, classes, 0.01)
    centres = [shapely.Polygon(f).centroid for f in footprints]
    truth = [(lib["box"].footprint_size, centres[0]), (lib["block"].footprint_size,
                                                      centres[1])]
    found = [w for w in ways if all(
        any(np.allclose(f.size, size) and np.hypot(f.x - c.x, f.y - c.y) < 0.01
            for f in w.footprints) for size, c in truth)]
    assert found, [(f.size, f.x, f.y) for w in ways for f in w.footprints]
    assert all(w.fit <= 3 * spl.SIGMAS**2 for w in ways)
    assert [w.fit for w in ways] == sorted(w.fit for w in ways)


def test_a_pair_off_each_others_middle_is_explained_where_it_stands(setup, tmp_path):
    """An L block 4 mm beyond a box's end, slid 3 cm off its middle: the blob's principal
    axis turns from theirs (here by more than 2 degrees), and a way (the L beside the
    box's side, slid along it) has the box's outline and the L's each within 1 cm of
    their centroids and at their yaws (modulo a half turn, as the vision gives them)."""
    lib = setup.library
    objects = pair(lib, "box", 0.62, -0.05, 0.0, "l_block", 0.0, 0.0, 0.004)
    objects[1]["y"] += 0.03
    placed = scenes.load_scene(lib, scene_file(tmp_path, objects)).objects
    footprints = [o.footprint(lib) for o in placed]
    assert len(vision.blobs(footprints, 0.01)) == 1
    union = vision.merged_footprint(0, footprints, scenes.Vision(2.0, 0.005, np.radians(2)),
                                    np.random.default_rng(1))
    assert abs(np.degrees(union.yaw)) > 2.0
    ways = spl.splits(prior_from_msg(union), spl.footprint_classes(
        [lib[n] for n in lib.names()]), 0.01)
    centres = [shapely.Polygon(f).centroid for f in footprints]
    found = [w for w in ways if all(
        any(np.allclose(f.size, lib[o.model].footprint_size)
            and abs(f.area - lib[o.model].footprint_area) < 1e-9
            and np.hypot(f.x - c.x, f.y - c.y) < 0.01 and abs(np.sin(f.yaw)) < 0.1
            for f in w.footprints) for o, c in zip(placed, centres, strict=True))]
    assert found, [(f.size, f.x, f.y, f.yaw) for w in ways for f in w.footprints]


@pytest.mark.parametrize("slide", [0.03, -0.03])
def test_a_block_slid_either_way_along_a_boxs_end_is_placed_at_its_yaw(setup, tmp_path,
                                                                      slide):
    """A block 4 mm beyond a box's end, slid 3 cm one way or the other along it (mirror
    images: the same moments, the blob's axis turned opposite ways), the pair turned 0.3
    rad: a way among the kept ones (scene.MAX_WAYS) has the block within 1 cm of where it
    stands and within 2 degrees of its yaw (modulo a half turn), and the box too."""
    lib = setup.library
    objects = pair(lib, "box", 0.62, -0.05, 0.3, "block", 0.3, 0.3, 0.004)
    objects[1]["x"] = float(objects[1]["x"] - slide * np.sin(0.3))
    objects[1]["y"] = float(objects[1]["y"] + slide * np.cos(0.3))
    placed = scenes.load_scene(lib, scene_file(tmp_path, objects)).objects
    footprints = [o.footprint(lib) for o in placed]
    assert len(vision.blobs(footprints, 0.01)) == 1
    union = vision.merged_footprint(0, footprints, scenes.Vision(2.0, 0.005, np.radians(2)),
                                    np.random.default_rng(1))
    ways = spl.splits(prior_from_msg(union), spl.footprint_classes(
        [lib[n] for n in lib.names()]), 0.01)[:scn.MAX_WAYS]
    centres = [shapely.Polygon(f).centroid for f in footprints]

    def there(f, o, c):
        turn = (f.yaw - o.yaw + np.pi / 2) % np.pi - np.pi / 2
        return (np.allclose(f.size, lib[o.model].footprint_size)
                and np.hypot(f.x - c.x, f.y - c.y) < 0.01 and abs(turn) < np.radians(2.0))

    assert any(all(any(there(f, o, c) for f in w.footprints)
                   for o, c in zip(placed, centres, strict=True)) for w in ways), [
        [(round(f.x, 3), round(f.y, 3), round(f.yaw, 3)) for f in w.footprints] for w in ways]


def test_a_small_square_pushed_into_an_ls_notch_goes_in_until_it_touches(setup):
    """The L's notch: a 2 cm square pushed against each side of the L touches it no
    further out than the L's outermost extent on that side, and there for some slide; on
    the side the notch opens to, some slide lets it in deeper (to the notch's inner
    side); slid past the L it touches nothing (NaN)."""
    lib = setup.library
    ell = next(c for c in spl.footprint_classes([lib[n] for n in lib.names()])
               if len(c.vertices) == 6)
    square = np.array([[0.0, 0.0], [0.02, 0.0], [0.02, 0.02], [0.0, 0.02]]) - 0.01
    block = spl.Outline(square, np.array([0.02, 0.02]), *area_moments(square))
    base = ell.vertices
    for side in range(4):
        normal = np.array([np.cos(side * np.pi / 2), np.sin(side * np.pi / 2)])
        along = np.array([-normal[1], normal[0]])
        outer = (base @ normal).max()
        slides = np.linspace((base @ along).min() - (block.vertices @ along).max() + 1e-3,
                             (base @ along).max() - (block.vertices @ along).min() - 1e-3, 41)
        push = spl._contact(ell, block.vertices, normal, along, slides)
        touched = push + (block.vertices @ normal).min()        # b's nearest side, there
        assert np.all(touched <= outer + 1e-9)
        assert np.nanmax(touched) == pytest.approx(outer, abs=1e-9)
    # The notch is on some side: there, some slide lets the block in deeper.
    deeper = []
    for side in range(4):
        normal = np.array([np.cos(side * np.pi / 2), np.sin(side * np.pi / 2)])
        along = np.array([-normal[1], normal[0]])
        slides = np.linspace(-0.15, 0.15, 301)
        push = spl._contact(ell, block.vertices, normal, along, slides)
        deeper.append(np.nanmin(push + (block.vertices @ normal).min())
                      < (base @ normal).max() - 0.005)
        far = spl._contact(ell, block.vertices, normal, along, np.array([0.5]))
        assert np.isnan(far[0])
    assert any(deeper)


def test_the_blobs_middle_tells_which_of_a_pair_stands_at_which_end(setup, tmp_path):
    """A box and a block 4 mm apart end to end: the blob's centroid is nearer the box, the
    middle of its length is not. Without the middle, a way with the two the other way
    round (the block's class at the lower end in x, the box's beyond it) explains the
    blob as well; with it, that way is out (about 15 sigma off) and the right one stays,
    the box's class within 1 cm of where it stands."""
    lib = setup.library
    objects = pair(lib, "box", 0.62, -0.05, 0.0, "block", 0.0, 0.0, 0.004)
    footprints = [o.footprint(lib) for o in scenes.load_scene(
        lib, scene_file(tmp_path, objects)).objects]
    union = vision.merged_footprint(0, footprints, scenes.Vision(2.0, 0.005, np.radians(2)),
                                    np.random.default_rng(1))
    prior = prior_from_msg(union)
    assert prior.middle is not None and abs(prior.middle) > 0.015     # 2 cm, less noise
    classes = spl.footprint_classes([lib[n] for n in lib.names()])
    centres = [shapely.Polygon(f).centroid for f in footprints]

    def box_and_block(ways, box_first):
        out = []
        for w in ways:
            sizes = [tuple(np.round(f.size, 4)) for f in w.footprints]
            if sorted(sizes) == [(0.1, 0.06), (0.16, 0.12)]:
                box, block = sorted(w.footprints, key=lambda f: -f.size[0])
                if (box.x < block.x) == box_first:
                    out.append(box)
        return out

    blind = spl.splits(dataclasses.replace(prior, middle=None), classes, 0.01)
    assert box_and_block(blind, True) and box_and_block(blind, False)
    seen = spl.splits(prior, classes, 0.01)
    assert not box_and_block(seen, False)
    assert any(np.hypot(b.x - centres[0].x, b.y - centres[0].y) < 0.01
               for b in box_and_block(seen, True))


def test_a_lone_objects_footprint_and_one_without_a_size_have_no_split(setup):
    lib = setup.library
    classes = spl.footprint_classes([lib[n] for n in lib.names()])
    box = footprint(0.6, 0.0, 0.0, np.diag([2.5e-5, 2.5e-5, 1e-3]), size=[0.16, 0.12],
                    size_std=0.005, area=0.0192)
    assert spl.splits(box, classes, 0.01) == []
    unsized = footprint(0.6, 0.0, 0.0, np.diag([2.5e-5, 2.5e-5, 1e-3]))
    assert spl.splits(unsized, classes, 0.01) == []


# -- one belief over the scene -----------------------------------------------------------------

def test_two_objects_4_cm_apart_are_each_recognized_and_no_goal_goes_near_the_other(
        setup, tmp_path):
    """A T block and a wedge 4 cm apart, the goals answered on the true objects: both are
    recognized, within the scene's budget, and every goal sent keeps the gripper and the
    beams clear of the other object's true solid."""
    lib = setup.library
    objects = pair(lib, "t_block", 0.62, -0.06, 0.0, "wedge", 0.0, np.pi / 2, 0.04)
    run, scene, truth = recognize_scene_offline(scene_file(tmp_path, objects), 0,
                                                setup=setup, oracle=True)
    assert run.finish.recognized, run.finish.message
    assert [o.best.model for o in scene.objects] == ["t_block", "wedge"]
    assert scene.goals <= scene.budget == 2 * ac.PARAMETERS["feature_budget"].default
    envelope = cl.Envelope.of(setup.cell.gripper)
    limits = setup.sensable.limits
    solids = [so.Solid.of(lib[o.model], hyp(o.model, *sp.matrix_to_location(o.pose)[[0, 1,
                                                                                    5]]))
              for o in truth.objects]
    previous = None
    for i, candidate in scene.history:
        assert cl.clear_goals([candidate], candidate.x[None], 0.05, envelope, limits,
                              [solids[1 - i]], previous)[0], candidate.label
        previous = cl.standoff_point(candidate, 0.05, limits.end_margin)
    assert {i for i, _ in scene.history} == {0, 1}


def two_boxes(setup, first=(0.6, -0.1), second=(0.6, 0.1)):
    fps = [footprint(x, y, 0.0, np.diag([2.5e-5, 2.5e-5, 1e-3]), size=[0.16, 0.12],
                     size_std=0.005, area=0.0192) for x, y in (first, second)]
    return scn.SceneRecognition(setup.recognizer, setup.sensable, fps, Support(0.2), 0.05)


def test_a_plane_sensed_on_the_neighbour_pairs_with_the_neighbour(setup):
    """A goal for the first box senses, by accident, a plane on the second's top (0.26 m,
    where the second stands): it goes to the second object's recognition, which pairs
    it with a top; the first takes the goal as sensing another object."""
    scene = two_boxes(setup)
    decision = scene.decide()
    assert isinstance(decision, ac.Sense)
    mine = scene.pending
    other = 1 - mine
    top = SensedFeature(sp.PLANE, np.array([0.6, 0.1 if other else -0.1, 0.26, 0, 0, 0]),
                        np.diag([1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4]))
    goals = scene.objects[mine].recognition.goals
    kind = scene.goal_ended(decision.candidate, None, (), top)
    assert kind == scn.ELSEWHERE
    assert scene.objects[other].recognition.features == [top]
    assert scene.objects[mine].recognition.features == []
    assert scene.objects[mine].recognition.goals == goals + 1 and scene.goals == 1
    best = scene.objects[other].recognition.best
    assert best.pairings == ("face_1",) and best.model in ("box", "chamfered_box")


def test_a_plane_on_its_own_object_stays_with_it(setup):
    scene = two_boxes(setup)
    decision = scene.decide()
    mine = scene.pending
    y = -0.1 if mine == 0 else 0.1
    top = SensedFeature(sp.PLANE, np.array([0.6, y, 0.26, 0, 0, 0]),
                        np.diag([1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4]))
    assert scene.goal_ended(decision.candidate, None, (), top) == ev.SENSED
    assert scene.objects[mine].recognition.features == [top]
    assert scene.objects[1 - mine].recognition.features == []


def test_a_footprint_no_model_fits_is_said_and_the_others_go_on(setup):
    fps = [footprint(0.6, -0.1, 0.0, np.diag([2.5e-5, 2.5e-5, 1e-3]), size=[0.16, 0.12],
                     size_std=0.005, area=0.0192),
           footprint(0.6, 0.12, 0.0, np.diag([2.5e-5, 2.5e-5, 1e-3]), size=[0.30, 0.03],
                     size_std=0.005, area=0.009)]
    scene = scn.SceneRecognition(setup.recognizer, setup.sensable, fps, Support(0.2), 0.05)
    assert [o.finish is None for o in scene.objects] == [True, False]
    assert scene.objects[1].finish.message == "no model fits footprint 2"
    assert isinstance(scene.decide(), ac.Sense) and scene.pending == 0


def test_an_object_whose_goals_are_all_out_of_reach_is_said_so(setup):
    """Every goal on the second object ends out of reach: it ends "could not run: out of
    reach"; the first goes on and is recognized."""
    scene = two_boxes(setup)
    oracle = syn.SensingOracle(setup.recognizer.models["box"],
                               np.array([0.6, -0.1, 0.2, 0.0, 0.0, 0.0]),
                               setup.sensable.limits, np.random.default_rng(0))
    while not isinstance(decision := scene.decide(), ac.Finish):
        c = decision.candidate
        if scene.pending == 1:
            scene.goal_ended(c, ev.ob.OUT_OF_REACH)
        else:
            end = oracle.sense(c.kind, c.x, c.length, c.span)
            scene.goal_ended(c, end.cause or None, end.by_products, end.feature)
    second = scene.objects[1]
    assert second.finish.message.startswith(scn.OUT_OF_REACH + " (")
    assert second.recognition.evidence.unreachable
    assert scene.objects[0].recognized and scene.objects[0].best.model == "box"


def test_two_stops_in_a_row_are_fatal_whichever_objects_they_were_for(setup):
    """The robot stopped at the end of a goal for one object, then at the end of the next,
    for the other: the scene's second stop in a row is fatal; a goal between them that
    ran resets the count."""
    scene = two_boxes(setup)
    first = scene.decide()
    assert scene.goal_ended(first.candidate, ev.ob.ROBOT_STOPPED) == ev.COULD_NOT_RUN
    scene.objects[scene.history[-1][0]].recognition.evidence.ruled_out.clear()
    second = scene.decide()
    assert scene.goal_ended(second.candidate, ev.ob.ROBOT_STOPPED) == ev.FATAL
    calm = two_boxes(setup)
    for cause in (ev.ob.ROBOT_STOPPED, ev.ob.NOT_FOUND, ev.ob.ROBOT_STOPPED):
        assert calm.goal_ended(calm.decide().candidate, cause) != ev.FATAL


def test_a_miss_on_a_blob_weighs_every_way_and_is_counted_once(setup, tmp_path):
    """A goal for one of a blob's objects that finds nothing: the scene counts one goal;
    every other recognition of the blob (the sibling, the other ways') holds the miss,
    not as a goal of its own (Evidence.missed_elsewhere), and so weighs its hypotheses
    by it."""
    lib = setup.library
    objects = pair(lib, "ramp", 0.62, -0.05, 0.0, "wedge", np.pi / 2, np.pi / 2, 0.004)
    path = scene_file(tmp_path, objects)
    truth = scenes.load_scene(lib, path)
    prints = vision.footprints_of(truth.objects, lib, truth.vision, np.random.default_rng(0))
    scene = scn.SceneRecognition(setup.recognizer, setup.sensable,
                                 [prior_from_msg(f) for f in prints], Support(0.2), 0.05)
    blob, = scene.blobs
    assert len(blob.pairs) >= 2
    decision = scene.decide()
    mine = scene.objects[scene.pending]
    assert scene.goal_ended(decision.candidate, ev.ob.NOT_FOUND) == ev.MISSED
    assert scene.goals == 1 and mine.recognition.goals == 1
    others = [r for pair in blob.pairs for r in pair if r is not mine.recognition]
    assert all(decision.candidate in r.evidence.misses for r in others)
    assert all(r.goals == 0 for r in others)


def test_a_contact_stops_every_object_and_the_scene(setup):
    scene = two_boxes(setup)
    decision = scene.decide()
    assert scene.goal_ended(decision.candidate, ev.ob.CONTACT) == ev.FATAL
    assert all(o.finish is not None and not o.recognized for o in scene.objects)
    assert all("the cell stopped (contact)" in o.finish.message for o in scene.objects)
    assert isinstance(scene.decide(), ac.Finish)


def test_a_touching_pair_seen_as_one_blob_is_split_into_its_two_models(setup, tmp_path):
    """A ramp and, 4 mm from its side, a wedge turned a quarter: one footprint, no model
    alone fits it; the goals answered on the true objects, the blob's likeliest way
    ends as the two objects they are, each recognized and within 3 sigma of its truth,
    side by side (not in one place)."""
    lib = setup.library
    objects = pair(lib, "ramp", 0.62, -0.05, 0.0, "wedge", np.pi / 2, np.pi / 2, 0.004)
    run, scene, truth = recognize_scene_offline(scene_file(tmp_path, objects), 0,
                                                setup=setup, oracle=True)
    assert len(scene.blobs) == 1 and [o.part for o in scene.objects] == [1, 2]
    assert run.finish.recognized, run.finish.message
    answers = {o.best.model: o.best for o in scene.objects}
    assert set(answers) == {"ramp", "wedge"}
    for obj in truth.objects:
        best = answers[obj.model]
        nees, _ = error_in_sigmas(sp.matrix_to_location(obj.pose), best.x, best.cov,
                                  lib_symmetries(setup, obj.model))
        assert nees < chi2.ppf(0.997, 6), (obj.model, nees)
    a, b = (so.Solid.of(lib[h.model], h) for h in answers.values())
    assert a.compatible(b)


def lib_symmetries(setup, model: str):
    return setup.recognizer.models[model].model.symmetries


# -- the scenes a study draws ------------------------------------------------------------------

def test_a_drawn_scene_has_its_gaps_and_a_touching_pair_when_asked(setup):
    lib = setup.library
    region = ((0.50, 0.76), (-0.20, 0.20))
    table = ((0.65, 0.0), (0.50, 0.70))
    for seed in range(6):
        objects = draw_scene(seed, lib.names(), 3, lib, region, gap=(0.03, 0.06),
                             touching=1.0, table=table)
        outlines = [_outline(lib, o["model"], o["x"], o["y"], o["yaw"]) for o in objects]
        assert len(objects) == 3
        assert 0.0 < outlines[0].distance(outlines[1]) <= TOUCHING_GAP + 1e-3
        others = [outlines[i].distance(outlines[j]) for i, j in ((0, 2), (1, 2))]
        assert min(others) >= 0.03 - 1e-3
        nearest = min(others)
        assert nearest <= 0.06 + 1e-3
    apart = draw_scene(0, lib.names(), 3, lib, region, touching=0.0, table=table)
    outlines = [_outline(lib, o["model"], o["x"], o["y"], o["yaw"]) for o in apart]
    gaps = [outlines[i].distance(outlines[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    assert min(gaps) >= 0.03 - 1e-3


def test_a_scene_trial_gives_a_row_per_true_object_with_the_scenes_goals(setup):
    data = yaml.safe_load(open(THREE))
    data.pop("draw")
    data["objects"] = pair(setup.library, "t_block", 0.62, -0.06, 0.0, "wedge", 0.0,
                           np.pi / 2, 0.04)
    rows = trials.study_trial(trials.RecognitionTrial("pair", data, 0, "information",
                                                      oracle=True))
    assert [r["true_model"] for r in rows] == ["t_block", "wedge"]
    assert all(set(r) == set(trials.SCENE_ROW_KEYS) for r in rows)
    assert all(r["right"] and not r["merged"] and r["objects"] == 2 for r in rows)
    assert rows[0]["scene_goals"] == rows[1]["scene_goals"] == sum(r["goals"] for r in rows)
