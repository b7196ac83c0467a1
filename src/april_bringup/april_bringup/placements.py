"""Where a recognition's objects stand: given by its scene, or drawn per seed (pure).

A study's scene (april_bringup.study) is an april_sim scene (april_sim.scene's format)
whose objects are either given, in ``objects:``, or drawn per seed, in ``draw:``
instead::

    draw:
      models: [box_8, step]     # the library's models to draw among; all if omitted
      x: [0.56, 0.68]           # world x range of the model frame (m); REGION's if omitted
      y: [-0.10, 0.10]          # world y range (m)
      yaw: [deg(-180), deg(180)]  # yaw range (rad, or deg(...)); any if omitted
      count: 3                  # objects per scene (1 to 5; 1 if omitted)
      gap: [0.03, 0.06]         # each next object this far from one before it (m)
      touching: 0.33            # the share of scenes whose first two objects touch

``draw_object`` draws one (the demo's draw, april_bringup.active.one_object_scene):
a model uniformly among those, x, y and yaw uniform in their ranges, all from the seed,
so that a seed gives the same placement to every choice and on every machine.
``draw_scene`` draws several: the first as one is, each next one of a model drawn
uniformly, at a yaw drawn uniformly, beside an object drawn before it at a gap uniform
in ``gap`` (along a direction drawn uniformly), at least the gap's least from every
other; with the chance ``touching``, the second stands against the first instead, at
its yaw or a quarter turn from it, square to it and side by side along one of its axes,
closer than TOUCHING_GAP: the fixed vision sees the two as one blob.
``load_study_scene`` reads and checks such a file, every placement its seeds draw
included (april_sim.scene's checks: an object wholly on the table, a model of the
library), with the file and the field named in any refusal.
"""

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
import yaml

from april_description.config_file import ConfigError, Section, load_yaml
from april_sim import scene as scenes

#: Where the demo's object stands (world x, y, m): within the tool's comfortable reach.
REGION = ((0.56, 0.68), (-0.10, 0.10))
#: The yaws the demo's object is drawn among (rad, about world z): any.
YAWS = (-math.pi, math.pi)
#: The gap between an object drawn and one before it, by default (m).
GAP = (0.03, 0.06)
#: Two objects that touch are at most this far apart (m): within the vision's default
#: resolution (april_sim.vision), so one blob.
TOUCHING_GAP = 0.008
#: The most objects a scene draws.
MOST_OBJECTS = 5
#: Draws of a scene tried before giving up on a seed.
ATTEMPTS = 200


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


def _outline(library, model: str, x: float, y: float, yaw: float):
    """A model's base outline at ``x, y, yaw`` (world, m, rad): a shapely polygon."""
    m = library[model]
    base = m.base_outline
    c, s = math.cos(yaw), math.sin(yaw)
    return shapely.Polygon(base @ np.array([[c, s], [-s, c]]) + [x, y])


def _beside(library, model: str, yaw: float, other, direction, gap: float) -> tuple:
    """Where ``model`` at ``yaw`` stands along ``direction`` (unit, world x, y) from
    ``other`` (its outline's centroid) ``gap`` (m) from its outline: the model frame's
    x, y, by bisection on the distance along the direction."""
    centre = np.array(other.centroid.coords[0])
    low, high = 0.0, 1.0
    for _ in range(40):
        r = (low + high) / 2
        x, y = centre + r * direction
        if _outline(library, model, x, y, yaw).distance(other) < gap:
            low = r
        else:
            high = r
    x, y = centre + high * direction
    return float(x), float(y)


def draw_scene(seed: int, models, count: int, library, region=REGION, yaws=YAWS, gap=GAP,
               touching: float = 0.0, table=None) -> list:
    """``count`` scene objects drawn from ``seed`` (module docstring), as a scene file
    writes them (``{name, model, x, y, yaw}``); their model frames' x, y within
    ``region``, and with ``table`` (``(centre (2,), size (2,))``, world m) their outlines
    wholly on it. Raises ValueError when ATTEMPTS draws found no such scene."""
    rng = np.random.default_rng(seed)
    models = list(models)
    touch = count >= 2 and rng.random() < touching
    (x0, x1), (y0, y1) = region
    top = _top(table)

    def off(outline) -> bool:
        return top is not None and not top.covers(outline)

    for _ in range(ATTEMPTS):
        placed = [draw_object(int(rng.integers(2**31)), models, region, yaws)]
        outlines = [_outline(library, placed[0]["model"], placed[0]["x"], placed[0]["y"],
                             placed[0]["yaw"])]
        if off(outlines[0]):
            continue
        for k in range(1, count):
            model = str(rng.choice(models))
            if k == 1 and touch:
                first = placed[0]
                yaw = first["yaw"] + (math.pi / 2 if rng.random() < 0.5 else 0.0)
                axis = first["yaw"] + math.pi / 2 * int(rng.integers(4))
                direction = np.array([math.cos(axis), math.sin(axis)])
                x, y = _beside(library, model, yaw, outlines[0], direction,
                               float(rng.uniform(0.001, TOUCHING_GAP)))
            else:
                yaw = float(rng.uniform(*yaws))
                angle = float(rng.uniform(-math.pi, math.pi))
                x, y = _beside(library, model, yaw, outlines[int(rng.integers(k))],
                               np.array([math.cos(angle), math.sin(angle)]),
                               float(rng.uniform(*gap)))
            outline = _outline(library, model, x, y, yaw)
            near = [outline.distance(o) for j, o in enumerate(outlines)
                    if not (touch and k == 1 and j == 0)]
            if (not (x0 <= x <= x1 and y0 <= y <= y1) or off(outline)
                    or (near and min(near) < gap[0])):
                break
            placed.append({"name": f"{model}_{k + 1}", "model": model, "x": round(x, 4),
                           "y": round(y, 4),
                           "yaw": round((yaw + math.pi) % (2 * math.pi) - math.pi, 4)})
            outlines.append(outline)
        if len(placed) == count:
            return placed
    raise ValueError(f"seed {seed}: no scene of {count} objects found in {ATTEMPTS} draws "
                     f"in x {x0:g} to {x1:g}, y {y0:g} to {y1:g} m")


def _top(table):
    """The table top of ``table`` (``(centre (2,), size (2,))``, world m) as a shapely box;
    None without a table."""
    if table is None:
        return None
    centre, size = np.asarray(table[0], dtype=float), np.asarray(table[1], dtype=float)
    return shapely.box(*(centre - size / 2), *(centre + size / 2))


def draw_on_table(seed: int, models, library, table, region=REGION, yaws=YAWS) -> dict:
    """``draw_object(seed, ...)``, drawn again (from ``seed``'s own sequence of seeds)
    while its outline is not wholly on ``table`` (``draw_scene``'s), at most ATTEMPTS
    times: a seed whose first draw stands on the table gives that draw."""
    drawn = draw_object(seed, models, region, yaws)
    top = _top(table)
    if top is None or library is None:
        return drawn
    rng = np.random.default_rng([seed, 1])
    for _ in range(ATTEMPTS):
        if top.covers(_outline(library, drawn["model"], drawn["x"], drawn["y"],
                               drawn["yaw"])):
            break
        drawn = draw_object(int(rng.integers(2**31)), models, region, yaws)
    return drawn


@dataclass(frozen=True)
class StudyScene:
    """A study's scene: its data (april_sim.scene's format, without ``draw``) and, when
    its objects are drawn per seed, how (``models``; ``region`` ((x0, x1), (y0, y1)),
    world m; ``yaws`` (low, high), rad; ``count``, ``gap`` (low, high) m, ``touching``:
    ``draw_scene``'s, with the ``library``); ``models`` empty when the scene gives its
    objects. ``label`` names it in messages and rows."""

    label: str
    data: dict
    models: tuple = ()
    region: tuple = REGION
    yaws: tuple = YAWS
    count: int = 1
    gap: tuple = GAP
    touching: float = 0.0
    library: object = None

    def placement(self, seed: int) -> dict:
        """The scene's data for ``seed``: with its own objects, or those ``seed`` draws
        (one: ``draw_on_table``; more: ``draw_scene``)."""
        if not self.models:
            return self.data
        table = self.data.get("table")
        table = None if not table else (table["centre"], table["size"])
        if self.count == 1:
            return {**self.data, "objects": [draw_on_table(seed, self.models, self.library,
                                                           table, self.region, self.yaws)]}
        return {**self.data, "objects": draw_scene(
            seed, self.models, self.count, self.library, self.region, self.yaws, self.gap,
            self.touching, table)}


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
        if not scene.objects:
            top.fail("a study's scene holds objects (or draws them: draw), this one none",
                     "objects")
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
    count = int(draw.number("count", 1, low=1, high=MOST_OBJECTS))
    gap = _range(draw, "gap", GAP)
    if not gap[0] > TOUCHING_GAP:
        draw.fail(f"expected gaps over {TOUCHING_GAP:g} m (closer is touching: "
                  f"touching:), got [{gap[0]:g}, {gap[1]:g}]", "gap")
    study = StudyScene(label, data, names, (_range(draw, "x", REGION[0]),
                                            _range(draw, "y", REGION[1])),
                       _range(draw, "yaw", YAWS), count, gap,
                       draw.number("touching", 0.0, low=0.0, high=1.0), library)
    if count != draw.number("count", 1):
        draw.fail(f"expected a whole number of objects, got {draw.number('count', 1):g}",
                  "count")
    draw.finish()
    for seed in seeds:
        _check_placement(study, seed, library, path)
    return study


def _check_placement(study: StudyScene, seed: int, library, path) -> None:
    """april_sim.scene's checks of the placement ``seed`` draws, refused naming
    ``path``."""
    try:
        placed = study.placement(seed)
    except ValueError as error:
        raise ConfigError(f"{path}: draw: {error}") from None
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder) / "scene.yaml"
        scratch.write_text(yaml.safe_dump(placed))
        try:
            scenes.load_scene(library, scratch)
        except ConfigError as error:
            problem = str(error).replace(f"{scratch}: ", "", 1)
            for k, o in enumerate(placed["objects"]):
                if problem.startswith(f"objects[{k}]"):
                    problem = (f"draw: seed {seed} draws {o['model']} at x {o['x']:g}, y "
                               f"{o['y']:g}, yaw {o['yaw']:g}:"
                               f"{problem[len(f'objects[{k}]'):]}")
                    break
            raise ConfigError(f"{path}: {problem}") from None
