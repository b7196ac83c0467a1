"""Stability of the compliance loop: the plant of the paper, its closed loop, its limits.

Pure numpy (no rclpy). Sagüés & Montano identified the open-loop plant from the velocity
corrections ``u = (dz', dtheta_x')`` to the frontal distances ``y = (d_RF, d_LF)`` as a
time-invariant model per axis (eqs. 2-3):

    ``x(k+1) = F x(k) + G u(k)``, ``y(k) = H x(k)``

with, for each axis ``alpha`` (``z`` from model M11, ``theta`` from M12), a six-state chain

    ``F_alpha`` = companion rows ``(-a1, -a2, -a3, 0, 0, 0)`` over a shift,
    ``G_alpha = (1, 0, 0, 0, 0, 0)^T``, output row ``h_alpha = (0, 0, 0, b1, b2, b3)``,

that is the ARX model ``y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3) + b1 u(k-4) + b2 u(k-5)
+ b3 u(k-6)``: a 4-sample delay. Both sensors see the translation alike and the rotation
with opposite signs, ``H = [[h_z, h_theta], [h_z, -h_theta]]``. Closing the loop with
``u = C (y_s - y)``, ``C = [[c1, c1], [-c2, c2]]`` (eq. 4) gives ``F* = F - G C H``
(eqs. 5-6), which splits into ``F*_z = F_z - 2 c1 G_z h_z`` and
``F*_theta = F_theta + 2 c2 G_theta h_theta``: the translation's eigenvalues depend on
``c1`` only, the rotation's on ``c2``. The loop is stable while all eigenvalues are inside
the unit circle; the gain where the root locus leaves it is the stability limit.

Units are the model's: Table 1's are per sample in the paper's units; a model identified
from the simulated cell (``identify_arx``) is per control period, ``u`` in m/s or rad/s and
``y`` in m, so its gains are in (m/s)/m and (rad/s)/m. Gains are signed: the stable
interval of each gain is reported with its sign, which follows the frames' conventions.
"""

from dataclasses import dataclass, field

import numpy as np

STATES = 6
DELAY = 4  # samples from u(k) to its first effect on y, in this model structure
START_POLES = (0.0, 0.25, 0.5, 0.75)  # lag poles the output-error fit starts from


@dataclass(frozen=True)
class PlantModel:
    """One axis of the plant: ``a = (a1, a2, a3)``, ``b = (b1, b2, b3)``, with standard
    deviations when it was identified (``nan`` otherwise)."""

    name: str
    a: tuple
    b: tuple
    a_std: tuple = (np.nan, np.nan, np.nan)
    b_std: tuple = (np.nan, np.nan, np.nan)
    residual_std: float = np.nan
    samples: int = 0

    def state_space(self) -> tuple:
        """``(F, G, h)``: shapes (6, 6), (6, 1), (1, 6)."""
        f = np.zeros((STATES, STATES))
        f[0, :3] = -np.asarray(self.a, dtype=float)
        f[1:, :-1] += np.eye(STATES - 1)
        g = np.zeros((STATES, 1))
        g[0, 0] = 1.0
        h = np.zeros((1, STATES))
        h[0, 3:] = self.b
        return f, g, h


#: Table 1 of the paper (estimates P and standard deviations sd): M11, the translational
#: model, and M12, the rotational one, identified at a far and a near robot location.
TABLE_1 = {
    "far": {
        "z": PlantModel("M11 far", (-1.0334, -0.0001, 0.0343), (0.1583, 0.7787, 0.0),
                        (0.0474, 0.0707, 0.0303), (0.0308, 0.0377, 0.0)),
        "theta": PlantModel("M12 far", (-1.6817, 0.6250, 0.0573), (0.0683, -0.2889, 0.0389),
                            (0.0587, 0.0954, 0.0385), (0.0192, 0.0306, 0.0291)),
    },
    "near": {
        "z": PlantModel("M11 near", (-1.9676, 1.2004, -0.2326), (0.1801, 0.0809, 0.0),
                        (0.0572, 0.0831, 0.0287), (0.0561, 0.0763, 0.0)),
        "theta": PlantModel("M12 near", (-1.0544, 0.1980, -0.1433),
                            (-0.0062, -0.0994, -0.6237), (0.0928, 0.1011, 0.026),
                            (0.0664, 0.0889, 0.0862)),
    },
}

#: The limits the paper gives for the far location (C_far).
PAPER_C_FAR = {"c1": 0.178, "c2": 0.196}


def full_closed_loop(model_z: PlantModel, model_theta: PlantModel, c1: float,
                     c2: float) -> np.ndarray:
    """``F* = F - G C H`` of both axes (eq. 5), shape (12, 12)."""
    fz, gz, hz = model_z.state_space()
    ft, gt, ht = model_theta.state_space()
    f = np.block([[fz, np.zeros_like(fz)], [np.zeros_like(ft), ft]])
    g = np.block([[gz, np.zeros_like(gz)], [np.zeros_like(gt), gt]])
    h = np.block([[hz, ht], [hz, -ht]])
    c = np.array([[c1, c1], [-c2, c2]])
    return f - g @ c @ h


def axis_closed_loop(model: PlantModel, axis: str, gain: float) -> tuple:
    """One axis of ``F*`` and its input from the setpoint, ``(F*_axis, G_in)``.

    ``axis`` is ``"z"`` (gain c1; output and setpoint the common distance of both sensors)
    or ``"theta"`` (gain c2; output and setpoint the half difference ``(RF - LF) / 2``).
    """
    f, g, h = model.state_space()
    sign = -1.0 if axis == "z" else 1.0
    return f + sign * 2.0 * gain * g @ h, -sign * 2.0 * gain * g


def bisect_boundary(holds, inside: float, outside: float, steps: int) -> tuple:
    """Narrow the boundary of ``holds`` between ``inside`` (where it holds) and
    ``outside`` (where it does not) by ``steps`` bisections; returns ``(inside, outside)``."""
    for _ in range(steps):
        mid = 0.5 * (inside + outside)
        if holds(mid):
            inside = mid
        else:
            outside = mid
    return inside, outside


def spectral_radius(model: PlantModel, axis: str, gain: float) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(axis_closed_loop(model, axis, gain)[0]))))


def stable_interval(model: PlantModel, axis: str, steps: int = 2000) -> tuple:
    """The interval of gains, next to zero, for which the axis is stable.

    The plant has a pole on the unit circle (an integrator), so the loop is marginal at a
    gain of 0 and stable, if at all, on one side of it. Gains are scanned on both sides up
    to a loop gain ``2 |c| sum|b|`` of 20, and the far end found by bisection.

    Returns
    -------
    (low, high) : tuple of float
        The stable interval (one end is 0), or ``(nan, nan)`` if no gain stabilizes it.
    """
    span = 20.0 / (2.0 * max(float(np.sum(np.abs(model.b))), 1e-12))
    grid = np.linspace(0.0, span, steps + 1)[1:]
    for sign in (1.0, -1.0):
        stable = [spectral_radius(model, axis, sign * c) < 1.0 for c in grid[:40]]
        if not any(stable):
            continue
        start = stable.index(True)
        inside, outside = grid[start], None
        for c in grid[start:]:
            if spectral_radius(model, axis, sign * c) >= 1.0:
                outside = c
                break
            inside = c
        if outside is None:
            return (0.0, span) if sign > 0 else (-span, 0.0)
        inside, _ = bisect_boundary(
            lambda c, sign=sign: spectral_radius(model, axis, sign * c) < 1.0,
            inside, outside, 60)
        return (0.0, inside) if sign > 0 else (-inside, 0.0)
    return (np.nan, np.nan)


def stability_limit(model: PlantModel, axis: str) -> float:
    """The signed gain where the root locus leaves the unit circle (``nan`` if none)."""
    low, high = stable_interval(model, axis)
    return high if high != 0.0 else low


def step_response(model: PlantModel, axis: str, gain: float, samples: int = 300) -> np.ndarray:
    """The axis' output after a unit setpoint step at k = 0, shape (samples,)."""
    f, g_in = axis_closed_loop(model, axis, gain)
    _, _, h = model.state_space()
    x = np.zeros((STATES, 1))
    out = np.empty(samples)
    for k in range(samples):
        out[k] = (h @ x).item()
        x = f @ x + g_in
    return out


def steady_state(model: PlantModel, axis: str, gain: float) -> float:
    """The final value of the unit step response of a stable loop (``h (I - F*)^-1 G``):
    1 when the plant integrates exactly, a little less otherwise."""
    f, g_in = axis_closed_loop(model, axis, gain)
    _, _, h = model.state_space()
    return (h @ np.linalg.solve(np.eye(STATES) - f, g_in)).item()


def overshoot(response: np.ndarray, final: float) -> float:
    """How far a step response goes past its final value, relative to it (0 for none)."""
    return max(0.0, (float(np.max(response)) - final) / abs(final))


def largest_gain_without_overshoot(model: PlantModel, axis: str, tolerance: float = 1e-3,
                                   samples: int = 600) -> float:
    """The largest gain (signed as the stable ones) whose step response never goes past its
    final value by more than ``tolerance`` (relative). Overshoot grows with the gain, so
    the first gain that overshoots bounds the search."""
    limit = stability_limit(model, axis)
    if not np.isfinite(limit):
        return np.nan

    def smooth(c):
        response = step_response(model, axis, c, samples)
        return overshoot(response, steady_state(model, axis, c)) <= tolerance

    inside, outside = 0.0, limit
    for c in np.linspace(0.0, limit, 201)[1:]:
        if not smooth(c):
            outside = c
            break
        inside = c
    else:
        return limit
    return bisect_boundary(smooth, inside, outside, 50)[0]


def root_locus(model: PlantModel, axis: str, gains) -> np.ndarray:
    """Eigenvalues of the axis' closed loop for each gain, shape (len(gains), 6)."""
    return np.array([np.linalg.eigvals(axis_closed_loop(model, axis, c)[0]) for c in gains])


@dataclass
class Analysis:
    """Limits per location: ``c1_max``, ``c2_max`` (stability) and the gains without
    overshoot, ``c1_no_overshoot``, ``c2_no_overshoot``."""

    locations: dict = field(default_factory=dict)

    def as_json(self) -> dict:
        out = {name: dict(values) for name, values in self.locations.items()}
        smooth = {}
        for gain in ("c1", "c2"):
            values = [v[f"{gain}_no_overshoot"] for v in self.locations.values()]
            # The gain safe at every location: the smallest magnitude, with its sign.
            smooth[gain] = min(values, key=abs) if values else np.nan
        out["no_overshoot"] = smooth
        return out


def analyse(models: dict) -> Analysis:
    """Stability limits and overshoot-free gains of ``{location: {"z": .., "theta": ..}}``."""
    result = Analysis()
    for location, axes in models.items():
        result.locations[location] = {
            "c1_max": stability_limit(axes["z"], "z"),
            "c2_max": stability_limit(axes["theta"], "theta"),
            "c1_no_overshoot": largest_gain_without_overshoot(axes["z"], "z"),
            "c2_no_overshoot": largest_gain_without_overshoot(axes["theta"], "theta"),
        }
    return result


# --------------------------------------------------------------------------------------------
# Identification
# --------------------------------------------------------------------------------------------

def identify_arx(u, y, name: str = "identified", method: str = "ls") -> PlantModel:
    """ARX identification in the paper's model structure.

    ``y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3) + b1 u(k-4) + b2 u(k-5) + b3 u(k-6) + e(k)``

    Parameters
    ----------
    u, y : array-like, shape (n,)
        Input (the correction of one axis) and output (the distance, or half the difference
        of the frontal distances for the rotation) per sample; ``u[k]`` is the input
        computed after ``y[k]`` was read. Offsets are removed (the means over the record).
    method : {"ls", "iv"}
        ``ls``: least squares, as the paper (consistent when the noise is an equation
        error). ``iv``: instrumental variables, the delayed inputs ``u(k-4) .. u(k-9)`` as
        instruments, consistent also when the noise is on the measured output, as the
        proximity sensors' is, provided ``u`` was not computed from ``y`` (an open-loop
        experiment).

    Returns
    -------
    PlantModel
        With the parameters' standard deviations (``s^2 (Phi^T Phi)^-1`` for ``ls``,
        ``s^2 (Z^T Phi)^-1 Z^T Z (Phi^T Z)^-1`` for ``iv``; ``s`` the residuals' standard
        deviation), as Table 1 gives them.

    Raises
    ------
    ValueError
        Too few samples, lengths that differ, values that are not finite, an unknown
        method, or an input that does not excite the plant (a singular regression).
    """
    if method not in ("ls", "iv"):
        raise ValueError(f"method: unknown {method!r} (known: ls, iv)")
    u, y = _check_record(u, y)
    first = DELAY + 5
    y = y - y.mean()
    u = u - u.mean()
    k = np.arange(first, len(y))
    phi = np.column_stack([-y[k - 1], -y[k - 2], -y[k - 3],
                           u[k - DELAY], u[k - DELAY - 1], u[k - DELAY - 2]])
    target = y[k]
    instruments = phi if method == "ls" else np.column_stack(
        [u[k - DELAY - i] for i in range(6)])
    cross = instruments.T @ phi
    if np.linalg.cond(cross) > 1e12:
        raise ValueError("the input does not excite the plant: the regression is singular")
    theta = np.linalg.solve(cross, instruments.T @ target)
    residual = target - phi @ theta
    s2 = float(residual @ residual / (len(target) - len(theta)))
    inverse = np.linalg.inv(cross)
    std = np.sqrt(np.diag(s2 * inverse @ (instruments.T @ instruments) @ inverse.T))
    return PlantModel(name, tuple(theta[:3]), tuple(theta[3:]), tuple(std[:3]),
                      tuple(std[3:]), float(np.sqrt(s2)), len(target))


def simulate_arx(model: PlantModel, u, noise=None) -> np.ndarray:
    """The ARX model's output for input ``u`` from rest, plus equation noise ``noise``."""
    from scipy.signal import lfilter

    u = np.asarray(u, dtype=float)
    e = np.zeros_like(u) if noise is None else np.asarray(noise, dtype=float)
    denominator = np.r_[1.0, model.a]
    return lfilter(np.r_[np.zeros(DELAY), model.b], denominator, u) + \
        lfilter([1.0], denominator, e)


def identify_output_error(u, y, name: str = "identified (output error)") -> PlantModel:
    """The same model structure fitted by its simulation error (an output-error model).

    Minimizes ``sum (y(k) - y0 - G(q) u(k))^2`` over ``a``, ``b`` and the offset ``y0``,
    with ``G(q) = q^-4 B(q^-1) / A(q^-1)`` simulated from the measured input alone. This is
    consistent when the noise is on the measured output, as the proximity sensors' is,
    where least squares on the ARX equation is biased (the regressors ``y(k-i)`` carry the
    noise). Started, as the plant's physics suggests, from an integrator behind a first-
    order lag of pole ``p`` (``a = (-(1 + p), p, 0)``) for each ``p`` of START_POLES, with
    the gain least squares gives to the first differences; the best fit is kept. Standard
    deviations from the Jacobian at the optimum.

    Parameters and raising as ``identify_arx``.
    """
    from scipy.optimize import least_squares

    u, y = _check_record(u, y)

    def residuals(theta):
        return theta[6] + simulate_arx(PlantModel("", tuple(theta[:3]), tuple(theta[3:6])),
                                       u) - y

    k = np.arange(DELAY, len(y))
    steps = np.diff(y, prepend=y[0])[k]
    gain = float(u[k - DELAY] @ steps / max(float(u[k - DELAY] @ u[k - DELAY]), 1e-300))
    fit = None
    with np.errstate(over="ignore", invalid="ignore"):
        for pole in START_POLES:  # an integrator behind a lag: the plant's physics
            start = np.r_[-(1.0 + pole), pole, 0.0, gain * (1.0 - pole), 0.0, 0.0, y[0]]
            trial = least_squares(residuals, start, x_scale="jac")
            if trial.success and np.all(np.isfinite(trial.x)) and \
                    (fit is None or trial.cost < fit.cost):
                fit = trial
    if fit is None:
        raise ValueError("the output-error fit did not converge from any start")
    dof = len(y) - len(fit.x)
    s2 = float(fit.fun @ fit.fun / dof)
    std = np.sqrt(np.diag(s2 * np.linalg.pinv(fit.jac.T @ fit.jac)))
    return PlantModel(name, tuple(fit.x[:3]), tuple(fit.x[3:6]), tuple(std[:3]),
                      tuple(std[3:6]), float(np.sqrt(s2)), len(y))


def _check_record(u, y) -> tuple:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"u and y must be 1-D of one length, got {u.shape} and {y.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError("u and y must be finite (drop samples with invalid readings)")
    if len(y) < DELAY + 25:
        raise ValueError(f"{len(y)} samples: the model needs at least {DELAY + 25}")
    return u, y


def prbs(samples: int, hold: int, rng) -> np.ndarray:
    """A pseudo-random binary sequence of +-1, each level held ``hold`` samples."""
    levels = rng.choice([-1.0, 1.0], size=samples // hold + 1)
    return np.repeat(levels, hold)[:samples]
