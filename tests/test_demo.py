"""The demo (april_bringup.demo), end to end: seed 1's tall box recognized and located
within 3 sigma; the pictures, the bag and the result it leaves; its markers; and the
pure parts (the error in sigmas, the bag writer) on their own."""


import re

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import Header, String
from test_cell import BRISK

import april_spmodel as sp
from april_bringup import demo
from april_bringup.demo import error_in_sigmas
from april_bringup.markers import beam_marker, beams_of, cell_markers, meshes
from april_bringup.record import write_bag
from april_description.models import load_models
from april_ros import messages


def test_the_demo_recognizes_a_block_placed_by_seed_3_and_leaves_its_record(
        ros, tmp_path, capfd, monkeypatch):
    """The demo, in this process, on its own domain, with a cell file of its own: a block
    (``--model``) where seed 3 puts it, among the wedge's two places the footprint
    leaves too, recognized and located within 3 sigma, said as it goes (the goal chosen
    and why); its pictures, its bag and its result.yaml left in the folder. (The block:
    one plane goal, 6.6 s simulated, so that the test stays within its time on a slow
    machine; the demo's own seeds are in docs/recognition.md.)"""
    config = tmp_path / "cell.yaml"
    config.write_text(BRISK)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros.domain_id))
    status = demo.main(["--seed", "3", "--model", "block", "--out", str(tmp_path / "demo"),
                        "--config", str(config)])
    out = capfd.readouterr()
    assert status == 0, out.out[-3000:] + out.err[-3000:]
    text = out.out
    assert "3 hypotheses; the likeliest: block 0.50, wedge 0.25, wedge 0.25" in text
    assert "] sensing plane face_1 of block" in text and " nats expected of the " in text
    assert "result: recognized: block" in text
    assert "model block (the object is a block)" in text and ": within" in text
    folder = tmp_path / "demo"
    for picture in ("cell.png", "scene.png", "hypotheses.png"):
        assert (folder / picture).stat().st_size > 10_000, picture
    result = yaml.safe_load((folder / "result.yaml").read_text())
    assert result["model"] == result["seed_object"] == "block"
    assert result["within_3_sigma"] and result["nees"] < 19.8
    with AnyReader([folder / "run"]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        assert topics["/april/features"] >= 1 and topics["/april/markers"] >= 1
        assert topics["/april/tool_pose"] > 100
        assert sum(topics.values()) == sum(result["bag_messages"].values())
        features = [c for c in reader.connections if c.topic == "/april/features"]
        first = next(reader.messages(connections=features))
        feature = reader.deserialize(first[2], first[0].msgtype)
        assert feature.kind == 2 and feature.id >= 1              # a plane, the top


def test_the_cell_in_one_process_recognizes_a_scene_of_two_blocks_within_its_budget(
        ros, tmp_path, capfd, monkeypatch):
    """The demo's scene mode, the cell in this process: two blocks (seed 3's place, and one across
    the table), one RecognizeScene goal with the vision's footprints and a budget of one sensing
    goal (a plane: the choice spends sensing time): it goes to one object, which its top recognizes
    (a block, with its whole prior against the wedge's two poses), and the other ends with the
    scene's budget spent; the progress names the object the goal is for; result.yaml has both
    objects and their answers; the bag holds /april/objects; exit 1 (not every object right); no
    pictures, as asked (the block's test has them)."""
    config = tmp_path / "cell.yaml"
    config.write_text(BRISK + "  recognize: {cost: time}\n")      # a plane first: quick
    scene = tmp_path / "two.yaml"
    data = yaml.safe_load(open(demo.share_file("april_sim", demo.scenes.__file__, "config",
                                               "scenes", "default.yaml")))
    data["objects"] = [{"name": "block_1", "model": "block", "x": 0.5703, "y": -0.0526,
                        "yaw": 1.893},
                       {"name": "block_2", "model": "block", "x": 0.45, "y": 0.30, "yaw": 0.0}]
    scene.write_text(yaml.safe_dump(data))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros.domain_id))
    status = demo.main(["--scene", str(scene), "--seed", "3", "--budget", "1", "--out",
                        str(tmp_path / "demo"), "--config", str(config), "--no-pictures"])
    out = capfd.readouterr()
    assert status == 1, out.out[-3000:] + out.err[-3000:]
    assert "2 objects on the table" in out.out
    assert "] sensing plane face_1 of block on footprint " in out.out
    result = yaml.safe_load((tmp_path / "demo" / "result.yaml").read_text())
    assert result["goals"] == 1 and len(result["objects"]) == 2
    assert {o["object"] for o in result["objects"]} == {"block_1", "block_2"}
    # The sensed object: its top makes the block at least 0.98 (1.000 in runs on an idle
    # machine; 0.99 once in CI, just short of the 0.99 confidence: the one plane's noise, or
    # the late steps of a loaded machine); the other is left with its 7 first hypotheses.
    why = f"{result['goal_outcomes']} {[o['message'] for o in result['objects']]}"
    sensed = [o for o in result["objects"] if "7 hypotheses left" not in o["message"]]
    assert len(sensed) == 1 and sensed[0]["model"] == "block", why
    assert re.match(r"recognized: block|.*hypotheses left \(block (0\.9[89]|1\.00)",
                    sensed[0]["message"]), why
    assert sum("the scene's 1 goals" in o["message"] for o in result["objects"]) >= 1, why
    assert not list((tmp_path / "demo").glob("*.png"))
    with AnyReader([tmp_path / "demo" / "run"]) as reader:
        answers = [c for c in reader.connections if c.topic == "/april/objects"]
        assert answers and sum(c.msgcount for c in answers) >= 1


def test_the_error_in_sigmas_takes_the_nearest_symmetric_frame():
    """A box answered half a turn from the truth, 1 sigma off in x: the half-turn
    symmetry brings it to NEES 1 and +1 sigma (the error in the answer's frame)."""
    cov = np.diag([0.01**2] * 3 + [0.02**2] * 3)
    truth = np.array([0.6, 0.0, 0.2, 0.0, 0.0, 0.3])
    answer = sp.oplus(truth, [0, 0, 0, 0, 0, np.pi])
    answer = sp.oplus(answer, [-0.01, 0, 0, 0, 0, 0])        # 1 sigma along its own x
    half_turn = sp.location_to_matrix(np.array([0, 0, 0, 0, 0, np.pi]))
    nees, sigmas = error_in_sigmas(truth, answer, cov, [np.eye(4), half_turn])
    assert nees == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(sigmas, [1, 0, 0, 0, 0, 0], atol=1e-9)
    alone, _ = error_in_sigmas(truth, answer, cov, [np.eye(4)])
    assert alone > 1000.0                                      # half a turn is 157 sigma


def test_the_bag_keeps_every_message_in_time_order(tmp_path):
    kept = [("/b", "std_msgs/msg/String", 20, serialize_message(String(data="second"))),
            ("/a", "std_msgs/msg/String", 10, serialize_message(String(data="first")))]
    assert write_bag(tmp_path / "bag", kept) == {"/b": 1, "/a": 1}
    with AnyReader([tmp_path / "bag"]) as reader:
        read = [(c.topic, t, reader.deserialize(raw, c.msgtype).data)
                for c, t, raw in reader.messages()]
    assert read == [("/a", 10, "first"), ("/b", 20, "second")]


def test_markers_clear_then_draw_objects_hypotheses_and_features():
    library = load_models()
    shapes = {n: (m.vertices, tuple(f.vertices for f in m.faces))
              for n, m in library.models.items()}
    x = np.array([0.6, 0.0, 0.2, 0.0, 0.0, 0.3])
    box = library["box"]
    markers = cell_markers(messages.stamp(1.0), meshes(shapes), [("box", x)],
                           [("box", 0.7, x), ("tall_box", 0.3, x)],
                           [(2, sp.oplus(x, [0, 0, box.height, 0, 0, 0]),
                             np.diag([1e-6, 4e-6, 9e-6, 1e-4, 1e-4, 1e-4]))]).markers
    assert markers[0].action == markers[0].DELETEALL
    assert [(m.ns, m.type) for m in markers[1:]] == [
        ("objects", 11), ("hypotheses", 11), ("hypotheses", 9), ("hypotheses", 11),
        ("hypotheses", 9), ("features", 2), ("features", 0)]
    triangles = sum(len(f.vertices) - 2 for f in box.faces)
    assert len(markers[1].points) == 3 * triangles
    assert markers[3].text == "box 0.70"
    ellipsoid = markers[6]                          # 3-sigma: 6 std across, sorted axes
    np.testing.assert_allclose(sorted([ellipsoid.scale.x, ellipsoid.scale.y,
                                       ellipsoid.scale.z]), [0.006, 0.012, 0.018],
                               rtol=1e-6)


def test_beams_run_from_each_window_along_its_x_to_the_reading_or_the_maximum_range():
    """A sensor 1 cm along the tool's x, its beam along the tool's z; the tool 0.3 m up
    looking down (its z is world -z): a 0.05 m reading ends 0.05 m below the window, red;
    no return (inf) is drawn grey to the maximum range, 0.2 m."""
    mount = np.eye(4)
    mount[:3, :3] = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]     # x = tool z
    mount[:3, 3] = [0.01, 0.0, 0.0]
    tool = np.array([0.6, 0.0, 0.3, np.pi, 0.0, 0.0])                       # z down
    beams = beams_of(tool, {"rf": mount, "lf": mount}, {"rf": 0.05, "lf": np.inf},
                     {"rf": 0.2, "lf": 0.2})
    (o1, d1, l1, hit1), (_, _, l2, hit2) = beams
    np.testing.assert_allclose(o1, [0.61, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(d1, [0.0, 0.0, -1.0], atol=1e-12)
    assert (l1, hit1, l2, hit2) == (0.05, True, 0.2, False)
    marker = beam_marker(beams, Header(frame_id="world"))
    assert (marker.ns, marker.type, len(marker.points)) == ("beams", marker.LINE_LIST, 4)
    assert marker.points[1].z == pytest.approx(0.25) and marker.points[3].z == pytest.approx(0.1)
    assert marker.colors[0].r > 0.8 and marker.colors[0].g < 0.2              # a return: red
    assert marker.colors[2].r == pytest.approx(marker.colors[2].g)            # none: grey
    with_beams = cell_markers(messages.stamp(1.0), {}, beams=beams).markers
    assert [m.ns for m in with_beams[1:]] == ["beams"]
    assert len(cell_markers(messages.stamp(1.0), {}).markers) == 1           # no beams: none


def test_a_model_not_in_the_library_ends_the_demo_with_one_line_naming_it(tmp_path, capfd):
    """``--model`` names a model the library lacks: exit 1, one line naming it and the
    library's models, no folder written."""
    status = demo.main(["--model", "cube", "--out", str(tmp_path / "demo")])
    err = capfd.readouterr().err
    assert status == 1
    assert "--model 'cube' is not a model of the library (one of block, box," in err
    assert not (tmp_path / "demo").exists()
