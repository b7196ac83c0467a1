"""The second model library, config/lookalikes.yaml of april_description: ten closed
polyhedra that the loader accepts, on one footprint the fixed vision cannot tell apart,
each a solid of its own, each with a top the frontal pair can sense."""

import itertools

import numpy as np
import pytest

import april_spmodel as sp
from april_description import models as models_module
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_recognition.models import compile_library
from april_recognition.sensable import Sensable, SensingLimits
from april_sensing.planning import Settings

FILE = share_file("april_description", models_module.__file__, "config", "lookalikes.yaml")
LIBRARY = load_models(FILE)
#: The rotations about z that map the footprint, a rectangle centred on the model frame's
#: origin, onto itself: a model turned so is the same model.
TURNS = (np.eye(3), np.diag([-1.0, -1.0, 1.0]))


def test_the_library_loads_ten_models_or_more():
    """The loader's checks pass (closure, planar and simple faces, no coplanar
    neighbours, the base on z = 0): at least ten models, each with its faces and a
    positive volume."""
    assert len(LIBRARY.names()) >= 10
    assert {"box_4", "box_6", "box_8", "ramp_x", "ramp_y", "chamfer_long", "chamfer_short",
            "chamfer_ends", "step", "ridge"} <= set(LIBRARY.names())
    for name in LIBRARY.names():
        m = LIBRARY[name]
        assert m.volume > 0 and len(m.faces) >= 6 and m.description


def test_every_model_has_the_one_footprint():
    """The box's 16 x 12 cm base for all: the same size and area, centred on the model
    frame, so that the vision's footprint (size, area, place) says nothing of which."""
    for name in LIBRARY.names():
        m = LIBRARY[name]
        np.testing.assert_allclose(m.footprint_size, [0.16, 0.12], atol=1e-12)
        assert m.footprint_area == pytest.approx(0.0192, abs=1e-12)
        np.testing.assert_allclose(m.footprint_origin, [0.0, 0.0], atol=1e-12)


def _vertex_set(vertices: np.ndarray) -> set:
    return {tuple(np.round(v, 6)) for v in vertices}


def test_the_models_are_pairwise_different_solids():
    """No two have the same vertices, as they stand or turned half a turn about z (the
    motions that keep the footprint): each is a solid of its own, not a copy under
    another name."""
    for a, b in itertools.combinations(LIBRARY.names(), 2):
        va, vb = LIBRARY[a].vertices, LIBRARY[b].vertices
        for turn in TURNS:
            assert _vertex_set(va @ turn.T) != _vertex_set(vb), f"{a} is {b}"


def test_each_stands_at_most_8_cm_high_and_has_a_top_the_pair_can_sense():
    """What tells them apart is sensed from above: none over 8 cm (no side face with room
    for the pair) and each with a plane target (a face with room for the pair's quarter
    turn) whose normal is within 5 deg of up."""
    settings = Settings.from_cell(load_cell())
    sensable = Sensable(compile_library(LIBRARY, settings.jump_threshold),
                        SensingLimits.from_settings(settings))
    for name in LIBRARY.names():
        m = LIBRARY[name]
        assert m.height <= 0.08 + 1e-12, name
        tops = [t for t in sensable.targets[name] if t.kind == sp.PLANE]
        normals = [m.face(t.feature).normal for t in tops]
        assert any(n[2] >= np.cos(np.radians(5.0)) for n in normals), name
        assert all(n[2] > 0.5 for n in normals), f"{name} has a side face to sense"
