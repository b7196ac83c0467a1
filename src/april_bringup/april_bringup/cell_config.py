"""The cell's configuration file (config/cell.yaml of april_bringup; pure Python).

``load_cell_config`` reads it, applies the command line's overrides and checks every
field, naming the file and the field of what is wrong; ``node_parameters`` says what
each node is started with. The cell executable (april_bringup.cell) starts the nodes.
"""

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from april_description.config_file import ConfigError
from april_sim.settings import PARAMETERS as SIM_PARAMETERS

#: The nodes a cell can start, by their names in the file: (module, node class,
#: executable of ``ros2 run``).
NODES = {
    "sim": ("april_sim.sim_node", "CellSimNode", "cell_sim"),
    "controller": ("april_control.controller_node", "ComplianceControllerNode",
                   "compliance_controller"),
    "sensing": ("april_sensing.sensing_node", "SensingServerNode", "sensing_server"),
    "recognition": ("april_recognition.recognition_node", "RecognitionNode",
                    "recognition_node"),
    "recognize": ("april_recognition.recognize_server", "RecognizeServerNode",
                  "recognize_server"),
}
#: The simulator's time modes, from its parameter table.
TIME_MODES = SIM_PARAMETERS["time_mode"].choices
EXECUTORS = ("single", "multi", "events")
FIELDS = ("scene", "seed", "time_mode", "nodes", "executor", "processes", "parameters")


@dataclass(frozen=True)
class CellConfig:
    """What a cell runs. ``scene`` a scene name or file; ``parameters`` per node name."""

    scene: str = "default"
    seed: int = 1
    time_mode: str = "synchronous"
    nodes: tuple = tuple(NODES)
    executor: str = "events"
    processes: bool = False
    parameters: dict = field(default_factory=dict)
    file: str = ""


def load_cell_config(path, scene: str | None = None, seed: int | None = None,
                     processes: bool | None = None, executor: str | None = None) -> CellConfig:
    """Read a cell file and apply the overrides (None: the file's).

    Raises
    ------
    ConfigError
        An unreadable or malformed file, an unknown field or node, a value of the
        wrong type or outside its choices: the message names the file and the field.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f"{path}: cannot read the cell file: {error}") from None
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a cell file is a mapping of {', '.join(FIELDS)}")
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise ConfigError(f"{path}: unknown field(s) {', '.join(unknown)}; the fields are "
                          f"{', '.join(FIELDS)}")
    if scene is not None:
        data["scene"] = scene
    if seed is not None:
        data["seed"] = seed
    if processes is not None:
        data["processes"] = processes
    if executor is not None:
        data["executor"] = executor
    config = CellConfig(file=str(path), **{k: v for k, v in data.items()
                                            if k in ("scene", "time_mode", "executor")})

    def bad(name, why):
        return ConfigError(f"{path}: {name}: {why}")

    if not isinstance(config.scene, str) or not config.scene:
        raise bad("scene", f"a scene name or file, got {config.scene!r}")
    seed_value = data.get("seed", CellConfig.seed)
    if isinstance(seed_value, bool) or not isinstance(seed_value, int) or seed_value < 0:
        raise bad("seed", f"an integer >= 0, got {seed_value!r}")
    if config.time_mode not in TIME_MODES:
        raise bad("time_mode", f"one of {', '.join(TIME_MODES)}, got {config.time_mode!r}")
    if config.executor not in EXECUTORS:
        raise bad("executor", f"one of {', '.join(EXECUTORS)}, got {config.executor!r}")
    nodes = data.get("nodes", list(NODES))
    if not isinstance(nodes, list) or not nodes:
        raise bad("nodes", f"a list of some of {', '.join(NODES)}")
    strange = [n for n in nodes if n not in NODES]
    if strange:
        raise bad("nodes", f"unknown node(s) {', '.join(map(str, strange))}; the nodes are "
                           f"{', '.join(NODES)}")
    if len(set(nodes)) != len(nodes):
        raise bad("nodes", "a node is named twice")
    in_processes = data.get("processes", False)
    if not isinstance(in_processes, bool):
        raise bad("processes", f"true or false, got {in_processes!r}")
    parameters = data.get("parameters") or {}
    if not isinstance(parameters, dict) or any(
            not isinstance(v, dict) for v in parameters.values()):
        raise bad("parameters", "a mapping from node names to mappings of parameters")
    strange = [n for n in parameters if n not in NODES]
    if strange:
        raise bad("parameters", f"unknown node(s) {', '.join(map(str, strange))}")
    return CellConfig(config.scene, seed_value, config.time_mode, tuple(nodes),
                      config.executor, in_processes, parameters, str(path))


def node_parameters(config: CellConfig, support_height: float) -> dict:
    """The parameters each node of ``config`` starts with, by node name: the scene, seed
    and time mode for the simulator, simulated time for the nodes that run on its clock,
    the table's height (m, world) for recognition; then the file's own."""
    sim_clock = {"use_sim_time": True}
    out = {
        "sim": {"scene_file": config.scene, "seed": config.seed,
                "time_mode": config.time_mode},
        "controller": dict(sim_clock),
        "sensing": dict(sim_clock),
        "recognition": {"support_height": support_height},
        "recognize": {"support_height": support_height},
    }
    return {name: {**out[name], **config.parameters.get(name, {})} for name in config.nodes}
