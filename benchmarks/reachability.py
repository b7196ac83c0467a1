"""Where the tool can point straight down over the table, and how far it can turn there.

    python benchmarks/reachability.py

For a grid of tool positions over the table and for the gripper on brackets of 0, 45 and
90 deg (``gripper.mount_pitch``; the cell file's is 90), it solves, by bounded least
squares from several starts, for joints within 95 % of the limits that put the tool there
pointing down (z = -world z) with its y axis at each tool yaw, 0 to 345 deg in steps of
15. A yaw counts as usable when a solution has the Jacobian's condition number under 25
(the sensing server's ``max_condition``; the simulator slows down from 30). It prints, per
position, the usable yaws' span and the best condition number. The plane strategy of
Fig. 3 needs a quarter turn about the tool z, with margin: docs/sim.md quotes this output.
"""

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from april_description import puma560
from april_description.cell import load_cell

STARTS = ([0.0, -0.5, -0.5, 0.0, -1.0, 0.0], [0.0, -0.5, -0.5, 3.1, 1.0, 3.1],
          [0.0, 0.5, -1.5, 0.0, -1.0, 0.0], [0.0, 0.5, -1.5, 3.0, 1.0, 3.0],
          [0.3, -1.0, 0.3, 3.0, 1.5, 3.3], [0.2, 0.3, -2.0, 0.0, -1.4, 0.2],
          [0.0, -0.5, 0.0, -1.0, -0.5, 1.0], [0.0, -0.5, 0.0, 1.0, 0.5, -1.0])
MAX_CONDITION = 25.0
YAWS = np.radians(np.arange(0.0, 360.0, 15.0))


def solve(tool_in_flange, target, yaw):
    """The best-conditioned solution within the limits, or None."""
    bound = puma560.JOINT_LIMITS * 0.95
    y_axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])

    def residual(q):
        t = puma560.forward_kinematics(q, tool_in_flange)
        return np.r_[t[:3, 3] - target, t[:3, 2] - [0, 0, -1], t[:3, 1] - y_axis]

    best = None
    for s in STARTS:
        fit = least_squares(residual, np.clip(s, -bound + 1e-3, bound - 1e-3),
                            bounds=(-bound, bound))
        if np.sqrt(2 * fit.cost) > 1e-6:
            continue
        cond = np.linalg.cond(puma560.jacobian(fit.x, tool_in_flange)[0])
        if best is None or cond < best:
            best = cond
    return best


def main():
    cell = load_cell()
    for degrees in (0, 45, 90):
        gripper = dataclasses.replace(cell.gripper, mount_pitch=np.radians(degrees))
        print(f"\nbracket {degrees} deg: usable tool yaws (condition < {MAX_CONDITION:g}), "
              "best condition number")
        for z in (0.30, 0.45):
            for x in (0.5, 0.65, 0.8):
                cells = []
                for y in (-0.2, 0.0, 0.2):
                    conds = [solve(gripper.tool_in_flange, np.array([x, y, z]), yaw)
                             for yaw in YAWS]
                    usable = [c for c in conds if c is not None and c < MAX_CONDITION]
                    best = f"{min(usable):4.1f}" if usable else "  - "
                    cells.append(f"y {y:+.1f}: {15 * len(usable):3d} deg / {best}")
                print(f"  x {x:.2f} z {z:.2f}  " + "   ".join(cells))


if __name__ == "__main__":
    main()
