"""``ros2 run april_control stability``: the stability analysis of the compliance loop.

    stability                      # Table 1 of the paper: a table of limits
    stability --json               # the same as JSON
    stability --models FILE.yaml   # other models (a_i, b_i per location and axis)
    stability --plots DIR          # root loci and step responses as PNG files in DIR

A models file maps locations to axes ``z`` and ``theta``, each with ``a`` and ``b`` (three
numbers each) and optionally ``a_std`` and ``b_std``::

    far:
      z: {a: [-1.0334, -0.0001, 0.0343], b: [0.1583, 0.7787, 0.0]}
      theta: {a: [-1.6817, 0.6250, 0.0573], b: [0.0683, -0.2889, 0.0389]}
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from april_control import stability as st
from april_description.config_file import ConfigError, load_yaml

AXES = ("z", "theta")


def load_plant_models(path) -> dict:
    """``{location: {"z": PlantModel, "theta": PlantModel}}`` from a models file.

    Raises
    ------
    april_description.config_file.ConfigError
        Naming the file, the field and the problem.
    """
    top = load_yaml(path)
    if not top.keys():
        top.fail("no locations")
    models = {}
    for location in top.keys():
        section = top.section(location)
        models[str(location)] = {}
        for axis in AXES:
            m = section.section(axis)
            std = {k: tuple(m.vector(k, 3, low=0.0)) if m.has(k) else (np.nan,) * 3
                   for k in ("a_std", "b_std")}
            models[str(location)][axis] = st.PlantModel(
                f"{location} {axis}", tuple(m.vector("a", 3)), tuple(m.vector("b", 3)),
                std["a_std"], std["b_std"])
            if not np.any(models[str(location)][axis].b):
                m.fail("all b are zero: the input does not reach the output", "b")
            m.finish()
        section.finish()
    top.finish()
    return models


def _plot(models: dict, analysis: st.Analysis, folder: Path) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    gains = {"z": "c1", "theta": "c2"}
    fig, axes = plt.subplots(len(models), 2, figsize=(10, 5 * len(models)), squeeze=False)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    for row, (location, pair) in enumerate(models.items()):
        for col, axis in enumerate(AXES):
            ax = axes[row][col]
            limit = analysis.locations[location][f"{gains[axis]}_max"]
            span = limit if np.isfinite(limit) else 1.0
            values = np.linspace(0.0, 1.3 * span, 300)
            poles = st.root_locus(pair[axis], axis, values)
            ax.plot(circle.real, circle.imag, "k:", lw=0.8)
            for i in range(poles.shape[1]):
                ax.scatter(poles[:, i].real, poles[:, i].imag, c=values, s=3, cmap="viridis")
            if np.isfinite(limit):
                at_limit = np.linalg.eigvals(st.axis_closed_loop(pair[axis], axis, limit)[0])
                ax.plot(at_limit.real, at_limit.imag, "rx", ms=8,
                        label=f"{gains[axis]} = {limit:.4g} (limit)")
                ax.legend(loc="lower left", fontsize=8)
            ax.set_aspect("equal")
            ax.set_xlim(-1.6, 1.6)
            ax.set_ylim(-1.6, 1.6)
            ax.set_title(f"{location}, {axis}: closed-loop poles, {gains[axis]} from 0 to "
                         f"{1.3 * span:.3g}", fontsize=9)
    fig.tight_layout()
    path = folder / "root_locus.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    fig, axes = plt.subplots(len(models), 2, figsize=(10, 3.5 * len(models)), squeeze=False)
    for row, (location, pair) in enumerate(models.items()):
        for col, axis in enumerate(AXES):
            ax = axes[row][col]
            found = analysis.locations[location]
            limit, smooth = found[f"{gains[axis]}_max"], found[f"{gains[axis]}_no_overshoot"]
            for gain, style in ((smooth, "-"), (0.5 * limit, "--"), (0.9 * limit, ":")):
                if np.isfinite(gain) and gain != 0:
                    response = st.step_response(pair[axis], axis, gain, 120)
                    ax.plot(response, style, label=f"{gains[axis]} = {gain:.4g}")
            ax.axhline(1.0, color="k", lw=0.5)
            ax.set_xlabel("sample")
            ax.set_title(f"{location}, {axis}: unit setpoint step", fontsize=9)
            ax.legend(fontsize=8)
    fig.tight_layout()
    path = folder / "step_responses.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def _table(models: dict, analysis: st.Analysis) -> str:
    lines = ["location  axis   model                     stability limit   no overshoot"]
    for location, pair in models.items():
        found = analysis.locations[location]
        for axis, gain in (("z", "c1"), ("theta", "c2")):
            m = pair[axis]
            coefficients = ", ".join(f"{v:+.4f}" for v in (*m.a, *m.b))
            lines.append(f"{location:<9} {axis:<6} a, b = {coefficients}")
            lines.append(f"{'':<16} {gain}_max = {found[f'{gain}_max']:.4g}"
                         f"{'':<14}{gain} = {found[f'{gain}_no_overshoot']:.4g}")
    smooth = analysis.as_json()["no_overshoot"]
    lines.append(f"gains without overshoot at every location: c1 = {smooth['c1']:.4g}, "
                 f"c2 = {smooth['c2']:.4g}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="stability", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the limits as JSON")
    parser.add_argument("--models", help="models file (default: Table 1 of the paper)")
    parser.add_argument("--plots", metavar="DIR", help="write root_locus.png and "
                                                       "step_responses.png into DIR")
    args, _ros = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    try:
        models = load_plant_models(args.models) if args.models else st.TABLE_1
    except ConfigError as error:
        print(f"stability: error: {error}", file=sys.stderr)
        return 1
    analysis = st.analyse(models)
    if args.json:
        print(json.dumps(analysis.as_json(), indent=2))
    else:
        source = args.models or "Table 1 of Sagues & Montano (M11: z, M12: theta)"
        print(f"Compliance loop stability, models from {source}\n")
        print(_table(models, analysis))
        if models is st.TABLE_1:
            print(f"\nThe paper gives C_far with c1 = {st.PAPER_C_FAR['c1']}, "
                  f"c2 = {st.PAPER_C_FAR['c2']}.")
    if args.plots:
        for path in _plot(models, analysis, Path(args.plots)):
            print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
