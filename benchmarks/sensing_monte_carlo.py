"""Monte Carlo of the sensing strategies on the simulated cell, and their cost.

    python benchmarks/sensing_monte_carlo.py [--trials 100] [--jobs 2] [--json FILE]

Each trial places the box (models.yaml) at a random pose on the default table, draws a
new simulator seed (sensor noise, robot positioning error), and senses its top face
(PLANE) and its -y top edge (EDGE) from hypotheses 1 cm and 3 deg off the truth in
random directions, with the sensing sequencer and the compliance law closing the loop on
the simulator without ROS (april_bringup.offline, the synchronous mode's timing). It reports:

- the mean NEES of each feature's bound components against the two-sided 95 % bounds of
  chi-square for that many trials (3 dof for a plane, 4 for an edge), and the fraction of
  trials whose NEES passes the one-trial 95 % quantile;
- the position error (along the bound position components) and the angle error of the
  estimate (rms), and their predicted standard deviations (rms);
- simulated time and wall time per feature (the wall time of the loop without ROS; the
  node graph adds its messaging: README, "Sensing").

A trial is april_bringup.trials.sensing_trial, installed, so that any worker runs it.
"""

import argparse
import json
import multiprocessing
from pathlib import Path

import numpy as np
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup.trials import SENSED as FEATURES
from april_bringup.trials import sensing_trial as trial

__all__ = ["FEATURES", "summarise", "trial"]


def summarise(rows: list) -> dict:
    summary = {}
    for name, (kind, _) in FEATURES.items():
        dof = len(sp.BOUND_COMPONENTS[kind])
        done = [r[name] for r in rows if "nees" in r[name]]
        failed = [r[name]["error"] for r in rows if "error" in r[name]]
        n = len(done)
        nees = np.array([r["nees"] for r in done])
        errors = np.array([r["bound_error"] for r in done])
        stds = np.array([r["bound_std"] for r in done])
        position = [i for i, c in enumerate(sp.BOUND_COMPONENTS[kind]) if c < 3]
        angle = [i for i, c in enumerate(sp.BOUND_COMPONENTS[kind]) if c >= 3]
        summary[name] = {
            "trials": len(rows), "sensed": n, "failed": failed,
            "contacts": int(sum(r[name]["contacts"] for r in rows)),
            "mean_nees": float(nees.mean()) if n else None, "dof": dof,
            "nees_bounds_95": [chi2.ppf(0.025, n * dof) / n, chi2.ppf(0.975, n * dof) / n]
            if n else None,
            "within_one_trial_95": float(np.mean(nees <= chi2.ppf(0.95, dof))) if n else None,
            "components": [sp.BOUND_COMPONENTS[kind]],
            "rms_error": np.sqrt((errors**2).mean(axis=0)).tolist() if n else None,
            "mean_error": errors.mean(axis=0).tolist() if n else None,
            "rms_std": np.sqrt((stds**2).mean(axis=0)).tolist() if n else None,
            "position_rms_mm": float(np.sqrt((errors[:, position]**2).sum(axis=1).mean()) * 1e3)
            if n else None,
            "angle_rms_mrad": float(np.sqrt((errors[:, angle]**2).sum(axis=1).mean()) * 1e3)
            if n else None,
            "sim_time_s": float(np.mean([r[name]["sim_time"] for r in rows])),
            "wall_time_s": float(np.mean([r[name]["wall"] for r in rows])),
        }
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write every trial and the summary here")
    args = parser.parse_args()
    with multiprocessing.Pool(args.jobs) as pool:
        rows = pool.map(trial, range(args.trials))
    summary = summarise(rows)
    labels = ("dpx", "dpy", "dpz", "dpsi", "dtheta", "dphi")
    for name, s in summary.items():
        print(f"\n{name}: {s['sensed']} of {s['trials']} sensed, {len(s['failed'])} failed, "
              f"{s['contacts']} contacts")
        for why in s["failed"]:
            print(f"  failed: {why}")
        if not s["sensed"]:
            continue
        lo, hi = s["nees_bounds_95"]
        inside = "inside" if lo <= s["mean_nees"] <= hi else "OUTSIDE"
        print(f"  mean NEES {s['mean_nees']:.3f} ({s['dof']} dof), 95% bounds for "
              f"{s['sensed']} trials [{lo:.3f}, {hi:.3f}]: {inside}; "
              f"{s['within_one_trial_95']:.0%} of trials under the one-trial 95% quantile")
        comps = [labels[c] for c in sp.BOUND_COMPONENTS[FEATURES[name][0]]]
        for c, rms, mean, std in zip(comps, s["rms_error"], s["mean_error"], s["rms_std"],
                                     strict=True):
            scale, unit = (1e3, "mm") if c in ("dpx", "dpy", "dpz") else (1e3, "mrad")
            print(f"  {c:>6}: rms error {rms * scale:7.3f} {unit}, mean {mean * scale:+7.3f}, "
                  f"predicted std (rms) {std * scale:7.3f} {unit}")
        print(f"  position error rms {s['position_rms_mm']:.2f} mm, angle error rms "
              f"{s['angle_rms_mrad']:.2f} mrad")
        print(f"  per {name}: {s['sim_time_s']:.1f} s simulated, {s['wall_time_s']:.2f} s wall "
              "(no ROS)")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "trials": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
