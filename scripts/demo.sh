#!/usr/bin/env bash
# make demo: runs what exists of the cell and says what it shows.
set -euo pipefail
cat <<'TXT'
APRIL demo. What exists so far: the workspace, the interfaces, the april command and the
SPmodel library. The cell itself (simulator, compliance controller, sensing server) does
not exist yet, so this demo shows the estimates the sensing server will compute: a plane
(Fig. 3 of the paper) and an edge (Fig. 4) from synthetic proximity readings with robot
positioning error and range noise, each error against its standard deviation.

$ april run april_sensing spmodel_demo     # ros2 run april_sensing spmodel_demo
TXT
if command -v april >/dev/null 2>&1; then
    april run april_sensing spmodel_demo
else
    ros2 run april_sensing spmodel_demo
fi
