"""Identify the compliance loop's plant on the simulated cell, predict its stability limits,
and find the limits the closed loop shows.

    python benchmarks/identify_cell.py [--samples 3000] [--seed 1]

At each location (the scenes plane_near and plane_far: the tool 5 cm over a light table,
at x = 0.52 m and 0.78 m) and for each axis (z: the frontal distances' mean from the
correction vz; theta: half their difference from wx):

1. an identification experiment: a PRBS correction (levels held 8 samples) plus a weak
   proportional hold on the start distance, so that the integrating plant stays in range;
   the ranges and the corrections are logged;
2. the model of the paper's structure (delay 4, three a, three b) fitted by least squares
   (ARX, the paper's method) and by its simulation error (output error), each with its
   standard deviations, and the stability limit each predicts (april_control.stability);
3. the observed limit: closed-loop runs, on the cell without sensor noise, of the law
   (april_control.compliance, the frontal pair, the other gain 0) from a setpoint off by
   a large and a small step (z: 5 mm, theta: 2 mm, and 0.2 mm for both), the gain bisected
   between converging and diverging runs;
4. for reference, the limit of the plant as the simulator builds it (delay 3 + 1 sample,
   lag pole exp(-T / lag), integrator).

Gains are signed (docs/control.md): in this cell the stable ones are negative.
"""

import argparse
import dataclasses

import numpy as np
import yaml

from april_control import compliance as law
from april_control import stability as st
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_sim import scene as scene_module
from april_sim import simulation as sim_states
from april_sim.scene import load_scene
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation

AXES = {"z": (2, -3.0, 0.02), "theta": (3, 40.0, 0.3)}  # twist row, hold gain, PRBS level
#: Setpoint offsets (m) of the closed-loop runs: large ones drive the joints into their
#: acceleration limits near the stability limit, small ones stay linear.
OFFSETS = {"z": {"large": 0.005, "small": 0.0002}, "theta": {"large": 0.002, "small": 0.0002}}
STOPS = (sim_states.JOINT_LIMIT, sim_states.SINGULARITY, sim_states.CONTACT)
LEVER = 0.036  # m: a frontal sensor's distance from the tool's x axis (the cell file's)


def simulation(location: str, seed: int, noise: bool = True) -> CellSimulation:
    """The cell over the plane of ``location``; without sensor noise if ``noise`` is off."""
    library = load_models()
    scene = share_file("april_sim", scene_module.__file__, "config", "scenes",
                       f"plane_{location}.yaml")
    cell = load_cell()
    if not noise:
        cell = dataclasses.replace(cell, sensors={
            n: dataclasses.replace(s, model=dataclasses.replace(s.model, noise_std=0.0))
            for n, s in cell.sensors.items()})
    return CellSimulation(cell, library, load_scene(library, scene), SimConfig(seed=seed))


def axis_output(ranges, axis: str) -> float:
    rf, lf = ranges["rf"].range, ranges["lf"].range
    return (rf + lf) / 2 if axis == "z" else (rf - lf) / 2


def experiment(sim: CellSimulation, axis: str, samples: int, rng) -> tuple:
    row, hold_gain, level = AXES[axis]
    sim.reset()
    excitation = level * st.prbs(samples, 8, rng)
    u, y, start = [], [], None
    for k in range(samples):
        out = axis_output(sim.step().ranges, axis)
        if not np.isfinite(out):
            raise RuntimeError(f"{axis} experiment left the sensors' range at sample {k}")
        start = out if start is None else start
        command = excitation[k] + hold_gain * (start - out)
        twist = np.zeros(6)
        twist[row] = command
        sim.command("correction", twist)
        u.append(command)
        y.append(out)
    return np.array(u), np.array(y)


def converges(sim: CellSimulation, axis: str, gain: float, offset: float,
              samples: int = 800) -> bool:
    """Whether the closed loop at ``gain`` shrinks its error's envelope from samples 100-200
    to the last 100 (a divergent run grows, or leaves the sensors' range). Run on the cell
    without sensor noise: near the limit the loop amplifies noise into oscillations that
    would hide whether the transient itself decays."""
    sim.reset()
    first = sim.step().ranges
    c1, c2 = (gain, 0.0) if axis == "z" else (0.0, gain)
    sign = np.array([1.0, 1.0]) if axis == "z" else np.array([1.0, -1.0])
    setpoints = np.array([first["rf"].range, first["lf"].range]) + offset * sign
    ranges = law.sensor_ranges(sim.cell)
    config = law.make_config(True, ["rf", "lf"], law.frontal_gain(c1, c2).ravel(),
                             setpoints, ranges)
    limits = law.Limits(1.0, 10.0)
    errors, readings = [], first
    for _ in range(samples):
        result = law.correction(config, {n: r.range for n, r in readings.items()}, ranges,
                                limits)
        if result.outcome == law.INVALID_READING:
            return False
        sim.command("correction", result.twist)
        step = sim.step()
        if step.state in STOPS:   # an oscillation that ran the robot into a stop
            return False
        readings = step.ranges
        e = result.errors
        errors.append((e[0] + e[1]) / 2 if axis == "z" else (e[0] - e[1]) / 2)
    errors = np.abs(np.array(errors))
    return float(errors[samples - 100:].max()) < float(errors[100:200].max())


def observed_limit(sim, axis: str, predicted: float, offset: float, steps: int = 8) -> tuple:
    inside, outside = 0.2 * predicted, 1.5 * predicted
    if not converges(sim, axis, inside, offset):
        return (np.nan, np.nan)
    while converges(sim, axis, outside, offset):
        inside, outside = outside, 1.5 * outside
        if abs(outside) > 10 * abs(predicted):
            return (inside, np.nan)
    return st.bisect_boundary(lambda c: converges(sim, axis, c, offset), inside, outside,
                              steps)


def built_plant(sim: CellSimulation, axis: str) -> st.PlantModel:
    pole = float(np.exp(-sim.config.period / sim.config.lag))
    gain = -sim.config.period * (1 - pole) if axis == "z" else \
        sim.config.period * (1 - pole) * LEVER
    return st.PlantModel(f"built {axis}", (-(1 + pole), pole, 0.0), (gain, 0.0, 0.0))


def _model_text(m: st.PlantModel) -> str:
    return ", ".join(f"{v:+.4g} ({s:.2g})" for v, s in zip((*m.a, *m.b),
                                                            (*m.a_std, *m.b_std), strict=True))


def identify(samples: int, seed: int, steps: int = 8) -> list:
    """Every location and axis: the fitted models, the limits they predict, the observed.

    Returns a list of dicts: ``location``, ``axis``, ``gain`` (c1 or c2), ``least_squares``,
    ``output_error`` and ``as_built`` (the predicted limits), ``observed_large`` and
    ``observed_small`` (``(converges at, diverges at)``, after ``steps`` bisections),
    and the fitted ``models``.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for location in ("near", "far"):
        sim = simulation(location, seed)
        quiet = simulation(location, seed, noise=False)
        try:
            for axis in AXES:
                u, y = experiment(sim, axis, samples, rng)
                ls = st.identify_arx(u, y, f"{location} {axis} LS")
                oe = st.identify_output_error(u, y, f"{location} {axis} OE")
                built = built_plant(sim, axis)
                limits = {m: st.stability_limit(model, axis) for m, model in
                          (("ls", ls), ("oe", oe), ("built", built))}
                seen = {size: observed_limit(quiet, axis, limits["built"], offset, steps)
                        for size, offset in OFFSETS[axis].items()}
                rows.append({"location": location, "axis": axis,
                             "gain": "c1" if axis == "z" else "c2",
                             "least_squares": limits["ls"], "output_error": limits["oe"],
                             "as_built": limits["built"],
                             "observed_large": list(seen["large"]),
                             "observed_small": list(seen["small"]),
                             "models": {"ls": ls, "oe": oe}})
        finally:
            sim.close()
            quiet.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rows = identify(args.samples, args.seed)
    print(f"Identification on the simulated cell: {args.samples} samples per experiment, "
          f"seed {args.seed}\n")
    for r in rows:
        ls, oe = r["models"]["ls"], r["models"]["oe"]
        print(f"{r['location']} {r['axis']}:")
        print(f"  LS (ARX)      a1 a2 a3 b1 b2 b3 (sd): {_model_text(ls)}")
        print(f"  output error  a1 a2 a3 b1 b2 b3 (sd): {_model_text(oe)}")
        print(f"  {r['gain']} limit predicted: LS {r['least_squares']:.4g}, output error "
              f"{r['output_error']:.4g}, plant as built {r['as_built']:.4g}")
        for size in ("large", "small"):
            inside, outside = r[f"observed_{size}"]
            print(f"  {r['gain']} limit observed, setpoint {OFFSETS[r['axis']][size] * 1e3:g} "
                  f"mm off: converges at {inside:.4g}, diverges at {outside:.4g}")
    print("\nModels file of the output-error fits (for `stability --models`):\n")
    models: dict = {}
    for r in rows:
        m = r["models"]["oe"]
        models.setdefault(r["location"], {})[r["axis"]] = {
            "a": [round(float(v), 6) for v in m.a], "b": [round(float(v), 8) for v in m.b],
            "a_std": [round(float(v), 6) for v in m.a_std],
            "b_std": [round(float(v), 8) for v in m.b_std]}
    print(yaml.safe_dump(models, default_flow_style=None))


if __name__ == "__main__":
    main()
