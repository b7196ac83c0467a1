"""Helpers of the simulator tests: quiet cells, small scenes, a looking-down tool pose."""

import numpy as np
import yaml

from april_description import puma560
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_sim.scene import load_scene
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation

CELL_FILE = share_file("april_description", puma560.__file__, "config", "cell.yaml")
MODELS_FILE = share_file("april_description", puma560.__file__, "config", "models.yaml")
DEFAULT_SCENE = load_scene(load_models())

#: A bar 16 cm long, 3 cm wide and 5 cm high, lying along its x: its top and sides are faces
#: narrower than the default frontal pair (72 mm) needs.
BAR = {"description": "bar, 16 x 3 x 5 cm", "reflectance": 0.8,
       "vertices": [[-0.08, -0.015, 0.0], [0.08, -0.015, 0.0], [0.08, 0.015, 0.0],
                    [-0.08, 0.015, 0.0], [-0.08, -0.015, 0.05], [0.08, -0.015, 0.05],
                    [0.08, 0.015, 0.05], [-0.08, 0.015, 0.05]],
       "faces": [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6],
                 [3, 0, 4, 7]]}

#: The tool pointing straight down (z = -world z), its y along world y.
LOOKING_DOWN = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])


def quiet_cell_file(tmp_path, **range_changes):
    """A copy of the cell file without sensor noise or positioning error."""
    data = yaml.safe_load(CELL_FILE.read_text())
    data["sensors"]["defaults"].update({"noise_std": 0.0, **range_changes})
    data["robot"]["positioning_std"] = [0.0] * 6
    path = tmp_path / "quiet_cell.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def scene_file(tmp_path, objects=(), table_reflectance=1.0, table_height=0.20,
               name="scene.yaml"):
    """A scene with the default table and start, and ``objects`` (dicts as in the file)."""
    data = {
        "table": {"centre": [0.65, 0.0], "size": [0.5, 0.7], "height": table_height,
                  "reflectance": table_reflectance},
        "robot": {"initial_joints": DEFAULT_SCENE.initial_joints.tolist()},
        "objects": list(objects),
    }
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def models_with_bar(tmp_path):
    """The model library with BAR in it as ``bar``: the file's path."""
    data = yaml.safe_load(MODELS_FILE.read_text())
    data["models"]["bar"] = BAR
    path = tmp_path / "models_with_bar.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def make_sim(cell_path=None, scene_path=None, models_path=None, **config):
    library = load_models(models_path)
    return CellSimulation(load_cell(cell_path), library, load_scene(library, scene_path),
                          SimConfig(**config))


#: The tool turned a quarter about its z from LOOKING_DOWN: the fingers close along world x.
QUARTER = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def fingers_round_a_block(tmp_path, opening, **config):
    """A gripper that opens to 12 cm (its default), the robot put with its fingers 2 cm
    down round a 6 cm block (0.62 to 0.68 m along world x, the fingers closing along it,
    5 mm off its middle), the fingers at ``opening``: ``(simulation, cell file)``."""
    cell = quiet_cell_file(tmp_path)
    data = yaml.safe_load(cell.read_text())
    data["gripper"]["opening"] = {"default": 0.12, "min": 0.0, "max": 0.12}
    cell.write_text(yaml.safe_dump(data))
    block = {"name": "b", "model": "block", "x": 0.65, "y": 0.0, "yaw": float(np.pi / 2),
             "reflectance": 1.0}
    sim = make_sim(cell, scene_file(tmp_path, [block]), **config)
    q, converged = puma560.inverse_kinematics(
        tool_at([0.65 + 0.005, 0.0, 0.23], LOOKING_DOWN @ QUARTER), sim.q, sim.tool_in_flange)
    assert converged
    sim.q = q
    sim.world.set_joints(q)
    assert sim.set_gripper(opening) == ""
    while sim.opening != opening:
        assert not sim.step().contacts
    return sim, cell


def tool_at(position, rotation=LOOKING_DOWN) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = position
    return t


def rotation_about_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
