#!/usr/bin/env bash
# make demo: runs what exists of the cell and says what it shows.
set -euo pipefail
if command -v april >/dev/null 2>&1; then RUN=(april run); else RUN=(ros2 run); fi

cat <<'TXT'
APRIL demo. What exists so far: the workspace, the interfaces, the april command, the
SPmodel library and the cell simulator. The compliance controller and the sensing server
do not exist yet.

1. The estimates the sensing server will compute: a plane (Fig. 3 of the paper) and an
   edge (Fig. 4) from synthetic proximity readings with the cell's robot positioning error
   and range noise, each error against its standard deviation.

$ april run april_sensing spmodel_demo     # ros2 run april_sensing spmodel_demo
TXT
"${RUN[@]}" april_sensing spmodel_demo

cat <<'TXT'

2. The cell simulator (docs/sim.md): the PUMA 560 at its start, the tool 40 cm over the
   table, pointing down. The left front sensor sees the block's top 15 cm below (its noise
   is about 1 cm at that range, 1 mm at 5 cm); the robot is idle, with no contact.

$ april run april_sim cell_sim &           # ros2 run april_sim cell_sim
$ april echo /april/range/lf --once        # ros2 topic echo --once /april/range/lf
$ april echo /april/robot_status --once
TXT
"${RUN[@]}" april_sim cell_sim --ros-args --log-level warn > /tmp/april-demo-sim.log 2>&1 &
SIM=$!
trap 'kill "$SIM" 2>/dev/null || true; wait "$SIM" 2>/dev/null || true' EXIT
if command -v april >/dev/null 2>&1; then
    april echo /april/range/lf --once --wait 20
    april echo /april/robot_status --once --wait 20
else
    ros2 topic echo --once /april/range/lf
    ros2 topic echo --once /april/robot_status
fi
