"""Starting rotations of an interpretation's location (numpy): the closed-form guesses
april_recognition.location.Locator refines.

Each direction pair ``(a, b)`` says the rotation R (model frame to world) takes the model's
unit direction ``a`` (a plane's normal, a line between two vertices) onto the sensed one
``b``, both (3,); an unsigned pair (an edge's line) may be either way. Two non-parallel
directions fix R (``kabsch``, the least-squares rotation); one fixes it up to a turn about
it, chosen by the footprint's yaw (``turned_to_yaw``).
"""

import numpy as np

import april_spmodel as sp


def yaw_of(r: np.ndarray) -> float:
    """The yaw (rad) of a rotation (3, 3): its x axis's heading in the world's xy."""
    return float(np.arctan2(r[1, 0], r[0, 0]))


def rotations(signed, unsigned) -> list:
    """Rotations R with R a = b for the direction pairs: signed ones as given, unsigned
    ones either way; every sign choice that two non-parallel directions allow."""
    pairs = list(signed)
    if spanning(pairs):
        return [kabsch(pairs)]
    candidates = [[]]
    for a, b in unsigned[:3]:
        candidates = [c + [(a, s * b)] for c in candidates for s in (1.0, -1.0)]
    out = []
    for extra in candidates:
        trial = pairs + extra
        if spanning(trial):
            r = kabsch(trial)
            if not any(np.allclose(r, o, atol=1e-9) for o in out):
                out.append(r)
    return out


def spanning(pairs) -> bool:
    """Whether the pairs' model directions hold two non-parallel ones (a cross product
    over 0.1: about 6 deg apart)."""
    axes = [a for a, _ in pairs]
    return any(np.linalg.norm(np.cross(axes[0], a)) > 0.1 for a in axes[1:]) if axes else False


def kabsch(pairs) -> np.ndarray:
    """The rotation (3, 3) that best takes each pair's ``a`` onto its ``b`` (a proper
    rotation: det +1)."""
    a = np.array([p for p, _ in pairs])
    b = np.array([q for _, q in pairs])
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit direction ``a`` onto ``b``."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.clip(a @ b, -1.0, 1.0))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        return sp.rotation_vector_to_matrix(np.pi * any_normal(a))
    return sp.rotation_vector_to_matrix(axis / s * np.arctan2(s, c))


def turned_to_yaw(start: np.ndarray, axis: np.ndarray, yaw) -> np.ndarray:
    """The rotation ``start`` turned about ``axis`` (world) so that the model frame's yaw
    is ``yaw`` (the best of 72 turns), or as it is for ``yaw`` None."""
    if yaw is None:
        return start
    turns = [sp.rotation_vector_to_matrix(axis * g) @ start
             for g in np.linspace(0.0, 2 * np.pi, 72, endpoint=False)]
    return min(turns, key=lambda r: abs(np.angle(np.exp(1j * (yaw_of(r) - yaw)))))


def any_normal(a: np.ndarray) -> np.ndarray:
    """A unit direction (3,) normal to unit ``a``."""
    v = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = v - (v @ a) * a
    return v / np.linalg.norm(v)
