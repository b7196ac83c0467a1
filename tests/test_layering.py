"""The import graph runs one way, bottom to top, and the pure cores import no ROS.

The order of the workspace is written once, in LEVELS: a package may import packages of
the levels below its own, never one of its own level or above. Its package.xml declares
what it imports. The modules in PURE import neither rclpy, nor pybullet, nor a message
package, directly or through the project modules they import.
"""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: The one-way order of the workspace, bottom first.
LEVELS = (
    ("april_interfaces", "april_spmodel"),     # messages; the SPmodel geometry (numpy)
    ("april_description",),                    # the cell described once (pure)
    ("april_ros",),                            # what every node shares (rclpy)
    ("april_sim", "april_control"),            # the robot stand-in; the controller
    ("april_sensing",),                        # the sequences and their server
    ("april_recognition",),                    # recognition by constraints
    ("april_bringup",),                        # composes the cell; nothing imports it
)
LEVEL = {package: i for i, names in enumerate(LEVELS) for package in names}

#: The science: modules that import no ROS and no simulator engine.
PURE = (
    "april_spmodel", "april_spmodel.validation", "april_spmodel.rotations",
    "april_spmodel.locations", "april_spmodel.poses", "april_spmodel.sensor",
    "april_spmodel.features", "april_spmodel.fusion", "april_spmodel.constraints",
    "april_spmodel.chi2",
    "april_description.arrays", "april_description.cell", "april_description.config_file",
    "april_description.models", "april_description.names", "april_description.parameters",
    "april_description.puma560", "april_description.health",
    "april_description.robot_states", "april_description.urdf",
    "april_sim.range_model", "april_sim.raycast", "april_sim.robot_controller", "april_sim.scene",
    "april_sim.vision", "april_sim.pacing", "april_sim.settings", "april_sim.health",
    "april_control.compliance", "april_control.stability", "april_control.health",
    "april_sensing.observations", "april_sensing.planning", "april_sensing.motions",
    "april_sensing.goals", "april_sensing.strategies", "april_sensing.runner",
    "april_sensing.health",
    "april_recognition.models", "april_recognition.sensed", "april_recognition.location",
    "april_recognition.recognizer", "april_recognition.synthetic", "april_recognition.files",
    "april_recognition.cli", "april_recognition.active", "april_recognition.sensable",
    "april_recognition.pruning", "april_recognition.choice", "april_recognition.evidence",
    "april_recognition.loop", "april_recognition.wording", "april_recognition.health",
    "april_recognition.answers", "april_recognition.blobs", "april_recognition.scene",
    "april_recognition.splits", "april_recognition.solids", "april_recognition.clearance",
    "april_recognition.predictions", "april_recognition.probes", "april_recognition.guesses",
    "april_bringup.cell_config", "april_bringup.pictures", "april_bringup.placements",
)
FORBIDDEN = ("rclpy", "pybullet", "rosidl_runtime_py", "april_interfaces", "april_ros")


def _packages() -> list:
    return sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())


def _modules() -> dict:
    """``module name -> file`` of every Python module under src/."""
    found = {}
    for package in _packages():
        for path in (SRC / package / package).rglob("*.py"):
            parts = path.relative_to(SRC / package).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _imports(path: Path) -> set:
    """Every module name ``path`` imports, at any depth of its code."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def test_every_package_has_its_place_in_the_order():
    assert set(_packages()) <= set(LEVEL), (
        f"packages not in LEVELS: {sorted(set(_packages()) - set(LEVEL))}")


def test_no_package_imports_one_of_its_level_or_above():
    crossings = []
    for name, path in _modules().items():
        own = name.split(".")[0]
        for imported in _imports(path):
            root = imported.split(".")[0]
            if root in LEVEL and root != own and LEVEL[root] >= LEVEL[own]:
                crossings.append(f"{path.relative_to(SRC)} imports {imported}")
    assert not crossings, "imports against the one-way order:\n" + "\n".join(crossings)


def _declared(package: str) -> set:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text for tag in ("depend", "exec_depend", "build_depend")
            for e in root.iter(tag)}


@pytest.mark.parametrize("package", [p for p in _packages() if p != "april_interfaces"])
def test_package_xml_declares_the_april_packages_it_imports(package):
    modules = _modules()
    used = {i.split(".")[0] for name, path in modules.items() if name.split(".")[0] == package
            for i in _imports(path)}
    used = {u for u in used if u in LEVEL and u != package}
    declared = {d for d in _declared(package) if d in LEVEL}
    assert used <= declared, f"{package} imports {sorted(used - declared)} undeclared"
    assert all(LEVEL[d] < LEVEL[package] for d in declared), (
        f"{package} declares a package of its level or above: {sorted(declared)}")


def _project_closure(start: str, modules: dict) -> set:
    """The modules ``start`` imports, through the project's own modules, transitively."""
    seen, todo, external = set(), [start], set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for imported in _imports(modules[name]):
            candidates = [imported, imported.rsplit(".", 1)[0]]
            inside = [c for c in candidates if c in modules]
            if inside:
                todo.extend(inside)
                parent = inside[0].split(".")[0]
                if parent in modules:
                    todo.append(parent)     # importing a.b runs a/__init__.py first
            else:
                external.add(imported)
    return external


@pytest.mark.parametrize("module", PURE)
def test_pure_modules_import_no_ros_and_no_simulator_engine(module):
    modules = _modules()
    assert module in modules, f"{module} is listed as pure but does not exist"
    external = _project_closure(module, modules)
    bad = sorted(e for e in external
                 if e.split(".")[0] in FORBIDDEN or e.split(".")[0].endswith(("_msgs", "_srvs")))
    assert not bad, f"{module} imports, directly or not: {bad}"


def test_the_checks_see_a_crossing_and_a_ros_import(tmp_path):
    """The parser catches what the tests above look for (in a file of the test's own)."""
    path = tmp_path / "probe.py"
    path.write_text("import rclpy\n\ndef f():\n    from april_sensing.motions import STOP\n")
    assert {"rclpy", "april_sensing.motions", "april_sensing.motions.STOP"} <= _imports(path)
