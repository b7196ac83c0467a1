"""The cell's fixed 2D vision, as a stand-in: noisy footprints of the objects (pure numpy).

For each object it reports where its footprint stands on the table and how it is turned,
without height or identity (recognition starts from it):

- ``x, y``: the world position of the footprint's centroid (the model's base face
  centroid, ``Model.footprint_origin``), with Gaussian noise;
- ``yaw``: the direction of the footprint's principal axis, the model frame's yaw with
  Gaussian noise, folded into (-pi/2, pi/2]: a camera from above cannot tell a direction
  from its opposite, so a model frame at ``yaw`` or ``yaw + pi`` gives the same footprint;
- ``length, width``: the footprint's extent along its principal axis and across it (the
  base's, ``Model.footprint_size``), with Gaussian noise of ``size_std``, and its
  ``area`` (``Model.footprint_area``) with the noise that gives it
  (``footprint_area_std``). Models
  of one base outline (a box, a taller box, a ramp on the same base) give the same
  footprint.
"""

from dataclasses import dataclass

import numpy as np

from april_description.models import footprint_area_std


@dataclass
class Footprint:
    """One footprint: blob id in the image, x and y (m, world), yaw (rad) and the (3, 3)
    covariance of (x, y, yaw) (m^2, m rad, rad^2)."""

    id: int
    x: float
    y: float
    yaw: float
    covariance: np.ndarray
    length: float = 0.0
    width: float = 0.0
    area: float = 0.0
    size_std: float = 0.0


def fold_half_turn(angle: float) -> float:
    """An angle folded into (-pi/2, pi/2] (rad): the same axis, either direction."""
    folded = (angle + np.pi / 2) % np.pi - np.pi / 2
    return float(np.pi / 2 if folded == -np.pi / 2 else folded)


def footprint_of(blob: int, obj, library, vision, rng) -> Footprint:
    """The footprint the vision reports for one scene object.

    Parameters
    ----------
    blob : int
        Index of the blob in this image.
    obj : april_sim.scene.SceneObject
    library : april_description.models.ModelLibrary
    vision : april_sim.scene.Vision
        Noise levels.
    rng : numpy.random.Generator
    """
    origin = library[obj.model].footprint_origin
    centre = obj.pose[:2, :2] @ origin + obj.pose[:2, 3]
    noise = rng.normal(0.0, 1.0, 3) * [vision.position_std, vision.position_std,
                                       vision.yaw_std]
    cov = np.diag([vision.position_std**2, vision.position_std**2, vision.yaw_std**2])
    model = library[obj.model]
    size = model.footprint_size + rng.normal(0.0, vision.size_std, 2)
    area = model.footprint_area + rng.normal(0.0, footprint_area_std(model.footprint_size,
                                                                     vision.size_std))
    return Footprint(blob, float(centre[0] + noise[0]), float(centre[1] + noise[1]),
                     fold_half_turn(obj.yaw + noise[2]), cov, float(size[0]),
                     float(size[1]), float(area), float(vision.size_std))

