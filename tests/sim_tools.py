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
DEFAULT_SCENE = load_scene(load_models())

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


def make_sim(cell_path=None, scene_path=None, **config):
    library = load_models()
    return CellSimulation(load_cell(cell_path), library, load_scene(library, scene_path),
                          SimConfig(**config))


def tool_at(position, rotation=LOOKING_DOWN) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = position
    return t


def rotation_about_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
