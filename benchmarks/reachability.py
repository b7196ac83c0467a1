"""Where the tool can point straight down over the table, with and without the bracket.

    python benchmarks/reachability.py

For a grid of tool positions over the table it solves, by bounded least squares from
several starts, for joints within 95 % of the limits that put the tool there pointing
down (z = -world z, y along world y), for the gripper on the cell's 45 deg bracket and for
the same gripper straight on the flange. It prints the residual (0: reachable) and the
Jacobian's condition number. docs/sim.md quotes its output.
"""

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from april_description import puma560
from april_description.cell import load_cell

STARTS = ([0.0, -0.5, -0.5, 0.0, -1.0, 0.0], [0.0, -0.5, -0.5, 3.1, 1.0, 3.1],
          [0.0, 0.5, -1.5, 0.0, -1.0, 0.0], [0.0, 0.5, -1.5, 3.0, 1.0, 3.0],
          [0.3, -1.0, 0.3, 3.0, 1.5, 3.3], [0.2, 0.3, -2.0, 0.0, -1.4, 0.2])


def solve(tool_in_flange, target):
    bound = puma560.JOINT_LIMITS * 0.95

    def residual(q):
        t = puma560.forward_kinematics(q, tool_in_flange)
        return np.r_[t[:3, 3] - target, t[:3, 2] - [0, 0, -1], t[:3, 1] - [0, 1, 0]]

    best = min((least_squares(residual, np.clip(s, -bound + 1e-3, bound - 1e-3),
                              bounds=(-bound, bound)) for s in STARTS),
               key=lambda r: r.cost)
    jac, _ = puma560.jacobian(best.x, tool_in_flange)
    return np.sqrt(2 * best.cost), np.linalg.cond(jac)


def main():
    cell = load_cell()
    mounts = {"45 deg bracket": cell.gripper,
              "straight": dataclasses.replace(cell.gripper, mount_pitch=0.0)}
    for label, gripper in mounts.items():
        print(f"\ngripper {label}: residual (m and unit vectors), condition number")
        for z in (0.30, 0.45):
            for x in (0.5, 0.65, 0.8):
                cells = []
                for y in (-0.2, 0.0, 0.2):
                    res, cond = solve(gripper.tool_in_flange, np.array([x, y, z]))
                    cells.append(f"y {y:+.1f}: {res:.0e} / {cond:5.1f}")
                print(f"  x {x:.2f} z {z:.2f}  " + "   ".join(cells))


if __name__ == "__main__":
    main()
