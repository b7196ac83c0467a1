"""Where the tool can point straight down over the table, and how far it can turn there.

    python benchmarks/reachability.py [--brackets 0 45 90] [--old-limits]

For a grid of tool positions over the table and for the gripper on brackets of 0, 45 and
90 deg (``gripper.mount_pitch``; the cell file's is 0, the gripper on the flange as in
Fig. 1 of the paper), it solves, by bounded least squares from random starts, for joints
5 deg inside the limits (the sensing server's ``joint_margin``) that put the tool there
pointing down (z = -world z) with its y axis at each tool yaw, 0 to 345 deg in steps of
15. A yaw counts as usable when a solution has the Jacobian's condition number under 25
(the sensing server's ``max_condition``; the simulator slows down from 30). It prints, per
position, the usable yaws' span and the best condition number: the plane strategy of
Fig. 3 needs a quarter turn about the tool z, with margin. docs/sim.md quotes this output.

``--old-limits`` uses the symmetric limits the cell was first built with (+-160, +-110,
+-135, +-266, +-100, +-266 deg), for comparison; they are not the PUMA 560's.
"""

import argparse
import dataclasses

import numpy as np
from scipy.optimize import least_squares

from april_description import puma560
from april_description.cell import load_cell

MAX_CONDITION = 25.0
MARGIN = np.radians(5.0)
YAWS = np.radians(np.arange(0.0, 360.0, 15.0))
STARTS = 12
OLD_LIMITS = np.radians([160.0, 110.0, 135.0, 266.0, 100.0, 266.0])


def solve(tool_in_flange, target, yaw, lower, upper, rng):
    """The best condition number of a solution within the limits, or None."""
    y_axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])

    def residual(q):
        t = puma560.forward_kinematics(q, tool_in_flange)
        return np.r_[t[:3, 3] - target, t[:3, 2] - [0, 0, -1], t[:3, 1] - y_axis]

    best = None
    for _ in range(STARTS):
        fit = least_squares(residual, rng.uniform(lower, upper), bounds=(lower, upper))
        if np.sqrt(2 * fit.cost) > 1e-6:
            continue
        cond = np.linalg.cond(puma560.jacobian(fit.x, tool_in_flange)[0])
        if best is None or cond < best:
            best = cond
    return best


def main(argv=None):
    parser = argparse.ArgumentParser(prog="reachability", description=__doc__.splitlines()[0])
    parser.add_argument("--brackets", type=float, nargs="+", default=[0.0, 45.0, 90.0],
                        help="gripper mount pitches to try, deg")
    parser.add_argument("--old-limits", action="store_true",
                        help="the first symmetric limits instead of the published ones")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    lower, upper = ((-OLD_LIMITS, OLD_LIMITS) if args.old_limits
                    else (puma560.JOINT_LOWER, puma560.JOINT_UPPER))
    print("limits:", "old symmetric" if args.old_limits else "published", "(deg):",
          ", ".join(f"{a:.0f}..{b:.0f}" for a, b in zip(np.degrees(lower), np.degrees(upper),
                                                       strict=True)))
    lower, upper = lower + MARGIN, upper - MARGIN
    rng = np.random.default_rng(args.seed)
    cell = load_cell()
    for degrees in args.brackets:
        gripper = dataclasses.replace(cell.gripper, mount_pitch=np.radians(degrees))
        print(f"\nbracket {degrees:g} deg: usable tool yaws (condition < {MAX_CONDITION:g}), "
              "best condition number")
        for z in (0.30, 0.45):
            for x in (0.5, 0.65, 0.8):
                cells = []
                for y in (-0.2, 0.0, 0.2):
                    conds = [solve(gripper.tool_in_flange, np.array([x, y, z]), yaw, lower,
                                   upper, rng) for yaw in YAWS]
                    usable = [c for c in conds if c is not None and c < MAX_CONDITION]
                    best = f"{min(usable):4.1f}" if usable else "  - "
                    cells.append(f"y {y:+.1f}: {15 * len(usable):3d} deg / {best}")
                print(f"  x {x:.2f} z {z:.2f}  " + "   ".join(cells), flush=True)


if __name__ == "__main__":
    main()
