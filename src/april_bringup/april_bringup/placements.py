"""Where a recognition's one object stands: given by its scene, or drawn per seed (pure).

A study's scene (april_bringup.study) is an april_sim scene (april_sim.scene's format)
whose one object is either given, in ``objects:``, or drawn per seed, in ``draw:``
instead::

    draw:
      models: [box_8, step]     # the library's models to draw among; all if omitted
      x: [0.56, 0.68]           # world x range of the model frame (m); REGION's if omitted
      y: [-0.10, 0.10]          # world y range (m)
      yaw: [deg(-180), deg(180)]  # yaw range (rad, or deg(...)); any if omitted

``draw_object`` draws one (the demo's draw, april_bringup.active.one_object_scene):
a model uniformly among those, x, y and yaw uniform in their ranges, all from the seed,
so that a seed gives the same placement to every choice and on every machine.
``load_study_scene`` reads and checks such a file, every placement its seeds draw
included (april_sim.scene's checks: an object wholly on the table, a model of the
library), with the file and the field named in any refusal.
"""

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from april_description.config_file import ConfigError, Section, load_yaml
from april_sim import scene as scenes

#: Where the demo's object stands (world x, y, m): within the tool's comfortable reach.
REGION = ((0.56, 0.68), (-0.10, 0.10))
#: The yaws the demo's object is drawn among (rad, about world z): any.
YAWS = (-math.pi, math.pi)


def draw_object(seed: int, models, region=REGION, yaws=YAWS) -> dict:
    """One scene object drawn from ``seed``: a model of ``models``, uniformly, at an x, y
    uniform in ``region`` ((x0, x1), (y0, y1), world m) and a yaw uniform in ``yaws``
    ((low, high), rad), as a scene file writes it (``{name, model, x, y, yaw}``, each
    number to 0.1 mm or 0.1 mrad)."""
    rng = np.random.default_rng(seed)
    model = str(rng.choice(list(models)))
    (x0, x1), (y0, y1) = region
    return {"name": f"{model}_1", "model": model,
            "x": round(float(rng.uniform(x0, x1)), 4),
            "y": round(float(rng.uniform(y0, y1)), 4),
            "yaw": round(float(rng.uniform(*yaws)), 4)}


@dataclass(frozen=True)
class StudyScene:
    """A study's scene: its data (april_sim.scene's format, without ``draw``) and, when
    its object is drawn per seed, how (``models``; ``region`` ((x0, x1), (y0, y1)), world
    m; ``yaws`` (low, high), rad); ``models`` empty when the scene gives its object.
    ``label`` names it in messages and rows."""

    label: str
    data: dict
    models: tuple = ()
    region: tuple = REGION
    yaws: tuple = YAWS

    def placement(self, seed: int) -> dict:
        """The scene's data for ``seed``: with its own object, or the one ``seed`` draws
        (``draw_object``)."""
        if not self.models:
            return self.data
        return {**self.data,
                "objects": [draw_object(seed, self.models, self.region, self.yaws)]}


def _range(section: Section, key: str, default) -> tuple:
    low, high = section.vector(key, 2, list(default))
    if not low < high:
        section.fail(f"expected [low, high] with low < high, got [{low:g}, {high:g}]", key)
    return (low, high)


def load_study_scene(path, library, seeds=(), label=None) -> StudyScene:
    """Read a study's scene and check it, with every placement ``seeds`` draw.

    Parameters
    ----------
    path : str or pathlib.Path
        The scene file.
    library : april_description.models.ModelLibrary
        The study's models.
    seeds : iterable of int
        The placements to check, for a scene that draws its object.
    label : str, optional
        Its name in rows (``path`` as given by default).

    Returns
    -------
    StudyScene

    Raises
    ------
    april_description.config_file.ConfigError
        Naming the file and the field: april_sim.scene's checks, a ``draw`` that is not
        valid, no object or more than one, a drawn object off the table.
    """
    label = str(path) if label is None else label
    top = load_yaml(path)
    data = dict(top.data)
    if "draw" not in data:
        scene = scenes.load_scene(library, path)
        if len(scene.objects) != 1:
            top.fail(f"a study's scene holds one object (or draws one: draw), this one "
                     f"{len(scene.objects)}", "objects")
        return StudyScene(label, data)
    draw = top.section("draw")
    if data.get("objects"):
        top.fail("give the object (objects) or draw it (draw), not both", "objects")
    data.pop("draw")
    data.pop("objects", None)
    names = tuple(draw.sequence("models", library.names()))
    if not names:
        draw.fail("expected at least one model", "models")
    for i, name in enumerate(names):
        if not isinstance(name, str) or name not in library:
            draw.fail(f"unknown model {name!r} (the library {library.file} has "
                      f"{', '.join(library.names())})", f"models[{i}]")
    study = StudyScene(label, data, names, (_range(draw, "x", REGION[0]),
                                            _range(draw, "y", REGION[1])),
                       _range(draw, "yaw", YAWS))
    draw.finish()
    for seed in seeds:
        _check_placement(study, seed, library, path)
    return study


def _check_placement(study: StudyScene, seed: int, library, path) -> None:
    """april_sim.scene's checks of the placement ``seed`` draws, refused naming
    ``path``."""
    placed = study.placement(seed)
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder) / "scene.yaml"
        scratch.write_text(yaml.safe_dump(placed))
        try:
            scenes.load_scene(library, scratch)
        except ConfigError as error:
            problem = str(error).replace(f"{scratch}: ", "", 1)
            if problem.startswith("objects[0]"):
                o = placed["objects"][0]
                problem = (f"draw: seed {seed} draws {o['model']} at x {o['x']:g}, y "
                           f"{o['y']:g}, yaw {o['yaw']:g}:{problem[len('objects[0]'):]}")
            raise ConfigError(f"{path}: {problem}") from None
