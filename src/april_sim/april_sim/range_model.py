"""The infrared proximity sensor's range model (pure numpy; no pybullet, no rclpy).

A sensor casts a cone of rays along the x axis of its frame: the axis and rings of 6, 12,
... rays out to half its field of view, each weighted by a Gaussian beam profile. The
simulator traces the rays; this module turns the hits into one reading as an infrared
sensor would:

- A ray returns if it hits within ``max_range`` and its signal
  ``reflectance cos(incidence) (max_range / d)^2`` reaches ``detection_threshold``:
  dark and tilted surfaces are seen less far.
- The beam's reading is the mean of the returning rays' distances, weighted by profile and
  received intensity ``reflectance cos(incidence) / d^2``. With ``intensity_bias`` b > 0,
  each ray's distance is read as ``d (reflectance cos(incidence))^(-b/2)``, as an
  intensity sensor calibrated on the reference surface reads it.
- Noise: Gaussian, standard deviation ``noise_std (d / reference_distance)^noise_exponent /
  sqrt(reflectance cos(incidence))`` (intensity-weighted means of the returning rays).

REP 117: ``-inf`` if the reading is under ``min_range`` (too close); ``+inf`` if no ray
returns, or the reading with its noise is past ``max_range``; ``nan`` if the returning
rays carry less than ``partial_return`` of the beam's weight (a spot half on an edge with
nothing behind it: the reading cannot be trusted).
"""

from dataclasses import dataclass

import numpy as np


def cone_rays(field_of_view: float, rings: int) -> tuple:
    """Directions and profile weights of a sensor's rays, in the sensor frame.

    Parameters
    ----------
    field_of_view : float
        Full cone angle (rad).
    rings : int
        Rings around the axis; ring ``k`` has ``6 k`` rays at ``k / rings`` of the half
        angle.

    Returns
    -------
    directions : numpy.ndarray, shape (n, 3)
        Unit vectors, the first along +x.
    weights : numpy.ndarray, shape (n,)
        Gaussian beam profile, 1 on the axis and ``exp(-2)`` at the cone's edge.
    """
    half = field_of_view / 2.0
    directions, weights = [np.array([1.0, 0.0, 0.0])], [1.0]
    for k in range(1, rings + 1):
        angle = half * k / rings
        for j in range(6 * k):
            around = 2 * np.pi * j / (6 * k) + (np.pi / (6 * k) if k % 2 == 0 else 0.0)
            directions.append(np.array([np.cos(angle), np.sin(angle) * np.cos(around),
                                        np.sin(angle) * np.sin(around)]))
            weights.append(np.exp(-2.0 * (k / rings) ** 2))
    return np.array(directions), np.array(weights)


@dataclass
class Reading:
    """One reading. ``range`` follows REP 117 (m, or +-inf, nan); ``variance`` (m^2) is what
    the sensor reports, from its nominal noise at the reading (0 if it is not finite)."""

    range: float
    variance: float
    returned_fraction: float


def make_reading(model, weights, distances, cos_incidence, reflectance, rng) -> Reading:
    """Turn the traced rays of one beam into a reading.

    Parameters
    ----------
    model : april_description.cell.RangeModel
        The sensor's range model.
    weights : numpy.ndarray, shape (n,)
        Beam profile of the rays (``cone_rays``).
    distances : numpy.ndarray, shape (n,)
        Distance to the first hit along each ray (m), ``inf`` where it hits nothing.
    cos_incidence : numpy.ndarray, shape (n,)
        Cosine of the angle between each ray and the surface normal it hits (0 to 1).
    reflectance : numpy.ndarray, shape (n,)
        Reflectance of the surface hit, (0, 1].
    rng : numpy.random.Generator
        Noise source.

    Returns
    -------
    Reading
    """
    return make_readings(model, weights, [distances], [cos_incidence], [reflectance], rng)[0]


def make_readings(model, weights, distances, cos_incidence, reflectance, rng) -> list:
    """``make_reading`` for k beams of one model and one ray pattern at once: the arrays
    of shape (k, n), a beam a row; the readings in row order, the noise drawn in that
    order (the same draws as k calls)."""
    distances = np.asarray(distances, dtype=float)
    signal = np.maximum(np.asarray(reflectance) * np.asarray(cos_incidence), 0.0)
    finite = np.isfinite(distances) & (distances > 0.0)
    safe = np.where(finite, distances, 1.0)
    returns = (finite & (distances <= model.max_range)
               & (signal * (model.max_range / safe) ** 2 >= model.detection_threshold))
    fractions = (returns * weights).sum(axis=1) / weights.sum()
    s = np.where(returns, signal, 1.0)                 # 1 where no return: no 0 ** -b
    apparent = safe * s ** (-model.intensity_bias / 2.0) if model.intensity_bias else safe
    intensity = np.where(returns, weights * s / safe**2, 0.0)
    total = intensity.sum(axis=1)
    out = []
    for k, fraction in enumerate(fractions.tolist()):
        if fraction == 0.0:
            out.append(Reading(np.inf, 0.0, 0.0))
            continue
        if fraction < model.partial_return:
            out.append(Reading(np.nan, 0.0, fraction))
            continue
        # The weighted mean as an offset from the first returning ray's distance: exactly
        # that distance when every ray reads it (a plane at max_range reads max_range).
        first = apparent[k, int(np.argmax(returns[k]))]
        mean = float(first + (intensity[k] * (apparent[k] - first)).sum() / total[k])
        mean_signal = float((intensity[k] * s[k]).sum() / total[k])
        std = model.nominal_std(mean) / np.sqrt(mean_signal)
        value = mean + float(rng.normal(0.0, std)) if std > 0 else mean
        if value < model.min_range:
            out.append(Reading(-np.inf, 0.0, fraction))
        elif value > model.max_range:
            out.append(Reading(np.inf, 0.0, fraction))
        else:
            out.append(Reading(value, float(model.nominal_std(value) ** 2), fraction))
    return out
