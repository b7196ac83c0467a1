"""Spots that tell two hypotheses apart (pure numpy; no rclpy).

A model's own targets (april_recognition.sensable) are spread over its faces for that
model alone. Two hypotheses that share a footprint (a block and an L block, an L block
and its mirror) differ where one has a face and the other nothing: the L's notch. A
probe is a plane goal there, found on one and a clean miss on the other, with the
fingers closed: on ``hyp``'s face, the point with the most room for the pair over which
``rival``'s object has nothing under the fingers (``probe_targets``). What it tells, and
whether it is safe on every plausible hypothesis, the chooser weighs as for any
candidate (april_recognition.choice).
"""

from dataclasses import replace
from functools import cache

import numpy as np

import april_spmodel as sp
from april_recognition.sensable import face_grid, spot_frame
from april_recognition.straddle import (
    RAY_START,
    circle_hits,
    first_hits,
    straddle_reasons,
    unsafe,
)

#: Probes are numbered from this spot on (``face_1 (spot 100)``), apart from a face's
#: own spots.
PROBE_SPOT = 100
#: The grid the probes are looked for on (m).
PROBE_STEP = 0.005


@cache
def _roomy(model, face_index: int, need: float) -> tuple:
    """The points of a model's face (model frame, on a PROBE_STEP grid) with at least
    ``need`` (m) of room all round, and their room: ``(points (n, 3), room (n,))``, made
    once per model, face and need (they do not depend on where the object is)."""
    face = model.model.faces[face_index]
    grid = face_grid(face, PROBE_STEP)
    room = face.room(grid)
    keep = room >= need
    return grid[keep], room[keep]


def probe_targets(sensable, hyp, rival, plausible=(), avoid=None,
                  radius: float = 0.02) -> list:
    """Plane targets on hypothesis ``hyp``'s model where ``rival``'s object has nothing:
    for each face of the model that has plane targets, the point of it (on a PROBE_STEP
    grid) with the most room, at least the pair's at its narrowest and a margin, over
    which every ray of the fingers' circle, of the beams' and the spot's, cast down from
    above any object along the face's normal, misses ``rival``'s object or meets it more
    than ``limits.reach`` below the spot; and that straddles none of the ``plausible``
    hypotheses' objects (april_recognition.straddle.unsafe, as for any candidate); and
    that is not within ``radius`` of any of ``avoid`` (the places already sensed or
    tried, so that the next probe is another). Each with the fingers closed (the
    narrowest span, its opening asked).

    Parameters
    ----------
    sensable : april_recognition.sensable.Sensable
    hyp, rival : april_recognition.recognizer.Hypothesis
        Their locations in world.
    plausible : sequence of Hypothesis
        The others the probe must be safe on.
    avoid : numpy.ndarray, shape (m, 3), optional
        Places (world, m) a probe keeps ``radius`` (m) from.

    Returns
    -------
    list of april_recognition.sensable.Target
        In the model frame of ``hyp``'s model, one per face at most.
    """
    limits = sensable.limits
    model, other = sensable.models[hyp.model], sensable.models[rival.model]
    span = limits.narrowest_span
    need = span / 2 + limits.margin
    opening = limits.opening_for(span) if limits.settings is not None else 0.0
    t_wm = sp.location_to_matrix(hyp.x)
    r, p = t_wm[:3, :3], t_wm[:3, 3]
    faces = {t.feature for t in sensable.targets[hyp.model] if t.kind == sp.PLANE}
    out = []
    for k, face in enumerate(model.model.faces):
        if face.name not in faces:
            continue
        grid, room = _roomy(model, k, need)
        if not len(grid):
            continue
        axes = r @ face.frame[:3, :3]                                  # world
        normal = axes[:, 2]
        spots = grid @ r.T + p
        # The spot's own ray first (one a point), then the circles for those it leaves.
        _, t = first_hits(other, rival, spots + RAY_START * normal, -normal)
        keep = t > RAY_START + limits.reach
        if avoid is not None and len(avoid):
            gaps = np.linalg.norm(spots[:, None] - np.asarray(avoid)[None], axis=2)
            keep &= gaps.min(axis=1) >= radius
        if not keep.any():
            continue
        grid, room, spots = grid[keep], room[keep], spots[keep]
        _, t = circle_hits(other, rival, spots, axes, (span / 2, need))   # beams, fingers
        clear = (t > RAY_START + limits.reach).all(axis=1)
        base = next(t for t in sensable.targets[hyp.model] if t.feature == face.name)
        target = replace(base, span=span, opening=opening)
        rows = np.flatnonzero(clear)
        if len(rows) and plausible:
            turn = spot_frame(face, np.zeros(3))[3:]
            local = np.column_stack([grid[rows], np.broadcast_to(turn, (len(rows), 3))])
            goals = sp.oplus(np.broadcast_to(hyp.x, local.shape), local)
            for h in plausible:
                safe = ~unsafe(straddle_reasons(sensable.models[h.model], h,
                                                [target] * len(rows), goals, limits),
                               h is hyp)
                rows, goals = rows[safe], goals[safe]
                if not len(rows):
                    break
        if not len(rows):
            continue
        best = rows[np.argmax(room[rows])]
        frame = spot_frame(face, grid[best])
        region = float(min(limits.plane_region, 2 * room[best]))
        out.append(replace(target, frame=frame, length=region, spot=PROBE_SPOT + k))
    return out
