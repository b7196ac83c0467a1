"""The recognition query file of ``recognize``: sensed features and the footprint (YAML).

    features:                      # sensed features, world frame
      - kind: plane                # plane | edge | vertex
        location: [x, y, z, psi, theta, phi]    # m, rad; R = Rz(phi) Ry(theta) Rx(psi)
        covariance: [36 numbers]   # Cov(e), row-major, in the feature's frame (SPmodel);
                                   # entries of components the feature leaves free are
                                   # ignored
        length: 0.12               # edges only, optional: the sensed length, m (a lower
                                   # bound)
        support_points: [[x, y, z], ...]   # optional
    prior:                         # optional: the fixed vision's footprint
      {x: 0.62, y: -0.05, yaw: 0.35, covariance: [9 numbers],
       size: [0.16, 0.12], size_std: 0.005,   # optional: its length and width, m,
       area: 0.0192}                          #   and area, m^2

Read through april_description.config_file, so a bad file fails with
``<file>: <field>: <problem>``; a feature that is not one (a NaN, a covariance that is not
PSD) with its index.
"""

import numpy as np
import yaml

from april_description.config_file import ConfigError, Section, load_yaml
from april_recognition.sensed import InputError, footprint, sensed_feature
from april_spmodel import KIND_NAMES


def load_query(path) -> tuple:
    """``(features, footprint or None)`` of a query file.

    Raises
    ------
    april_description.config_file.ConfigError
        Naming the file, the field and the problem.
    """
    top = load_yaml(path)
    features = []
    for i, raw in enumerate(top.sequence("features", [])):
        f = Section(raw, top.file, f"features[{i}]")
        kind = f.string("kind", choices=tuple(KIND_NAMES.values()))
        location = f.vector("location", 6)
        covariance = f.vector("covariance", 36)
        length = f.number("length", 0.0, low=0.0) if f.has("length") else 0.0
        points = f.sequence("support_points", [])
        points = [f.check_vector(p, f"support_points[{k}]", 3) for k, p in enumerate(points)]
        f.finish()
        try:
            features.append(sensed_feature(kind, location, covariance, length,
                                           np.reshape(points, (-1, 3)),
                                           f"{top.file}: features[{i}]"))
        except InputError as error:
            raise ConfigError(str(error)) from None
    prior = None
    if top.has("prior"):
        p = top.section("prior")
        values = (p.number("x"), p.number("y"), p.number("yaw"), p.vector("covariance", 9))
        size = p.vector("size", 2, low=0.0) if p.has("size") else None
        size_std = p.number("size_std", 0.005, low=0.0, low_open=True) if size else 0.0
        area = p.number("area", 0.0, low=0.0) if size else 0.0
        p.finish()
        try:
            prior = footprint(*values, name=f"{top.file}: prior", size=size,
                              size_std=size_std, area=area)
        except InputError as error:
            raise ConfigError(str(error)) from None
    top.finish()
    return features, prior


def query_text(features, prior=None) -> str:
    """A query file's text for ``features`` (SensedFeature) and a footprint (for tests and
    for writing what a node saw)."""
    data = {"features": []}
    for f in features:
        item = {"kind": KIND_NAMES[f.kind],
                "location": [float(v) for v in f.x],
                "covariance": [float(v) for v in np.ravel(f.cov)]}
        if f.length:
            item["length"] = float(f.length)
        if len(f.support_points):
            item["support_points"] = [[float(v) for v in p] for p in f.support_points]
        data["features"].append(item)
    if prior is not None:
        data["prior"] = {"x": float(prior.x), "y": float(prior.y), "yaw": float(prior.yaw),
                         "covariance": [float(v) for v in np.ravel(prior.cov)]}
        if prior.size is not None:
            data["prior"]["size"] = [float(v) for v in prior.size]
            data["prior"]["size_std"] = float(prior.size_std)
            if prior.area:
                data["prior"]["area"] = float(prior.area)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=99)


__all__ = ["ConfigError", "load_query", "query_text"]
