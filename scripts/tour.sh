#!/usr/bin/env bash
# make tour: the cell part by part (the SPmodel estimates, the simulator, the compliance
# loop, the stability analysis, one sensing goal), each command shown before it runs.
set -euo pipefail
if command -v april >/dev/null 2>&1; then RUN=(april run); else RUN=(ros2 run); fi

cat <<'TXT'
APRIL, part by part: the SPmodel estimates, the cell simulator, the compliance loop, the
stability analysis and one sensing goal (make demo runs the whole cell at once).

1. The estimates the sensing server will compute: a plane (Fig. 3 of the paper) and an
   edge (Fig. 4) from synthetic proximity readings with the cell's robot positioning error
   and range noise, each error against its standard deviation.

$ april run april_sensing spmodel_demo     # ros2 run april_sensing spmodel_demo
TXT
"${RUN[@]}" april_sensing spmodel_demo

cat <<'TXT'

2. The cell simulator (docs/sim.md): the PUMA 560 at its start, the tool 40 cm over the
   table, pointing down. The left front sensor sees the box's top 14 cm below (its noise
   is about 1 cm at that range, 1 mm at 5 cm); the robot is idle, with no contact.

$ april run april_sim cell_sim --ros-args -p time_mode:=lockstep &
#   (ros2 run april_sim cell_sim ...; lockstep: with no controller to wait for)
$ april echo /april/range/lf --once        # ros2 topic echo --once /april/range/lf
$ april echo /april/robot_status --once
TXT
"${RUN[@]}" april_sim cell_sim --ros-args --log-level warn -p time_mode:=lockstep \
    > /tmp/april-demo-sim.log 2>&1 &
SIM=$!
trap 'kill "$SIM" 2>/dev/null || true; wait "$SIM" 2>/dev/null || true' EXIT
if command -v april >/dev/null 2>&1; then
    april echo /april/range/lf --once --wait 20
    april echo /april/robot_status --once --wait 20
else
    ros2 topic echo --once /april/range/lf
    ros2 topic echo --once /april/robot_status
fi

cat <<'TXT'

3. The compliance loop: the simulator in synchronous mode with the tool 5 cm over a
   plane, the compliance controller, and the frontal pair asked to hold 7 cm
   (c1 = -8 (m/s)/m, c2 = -100 (rad/s)/m, inside this cell's limits of about -20 and
   -550: docs/control.md). A few seconds later the errors d_s - d_c are down to the
   sensors' noise (about 2 mm at 7 cm) and the correction is small.

$ april run april_sim cell_sim --ros-args -p scene_file:=plane_far &    # synchronous
$ april run april_control compliance_controller --ros-args -p use_sim_time:=true &
$ april call /april/set_compliance april_interfaces/srv/SetCompliance \
    '{enable: true, sensors: [rf, lf], setpoints: [0.07, 0.07],
      gain_matrix: [0,0, 0,0, -8,-8, 100,-100, 0,0, 0,0]}'
$ april echo /april/compliance_status --once
TXT
kill "$SIM" 2>/dev/null || true
wait "$SIM" 2>/dev/null || true
"${RUN[@]}" april_sim cell_sim --ros-args --log-level warn -p scene_file:=plane_far \
    > /tmp/april-demo-sim.log 2>&1 &
SIM=$!
"${RUN[@]}" april_control compliance_controller --ros-args --log-level warn \
    -p use_sim_time:=true > /tmp/april-demo-controller.log 2>&1 &
CONTROLLER=$!
trap 'kill "$SIM" "$CONTROLLER" 2>/dev/null || true; wait 2>/dev/null || true' EXIT
REQUEST='{enable: true, sensors: [rf, lf], setpoints: [0.07, 0.07],
  gain_matrix: [0,0, 0,0, -8,-8, 100,-100, 0,0, 0,0]}'
if command -v april >/dev/null 2>&1; then
    april call /april/set_compliance april_interfaces/srv/SetCompliance "$REQUEST" --timeout 20
    sleep 3
    april echo /april/compliance_status --once --wait 20
else
    ros2 service call /april/set_compliance april_interfaces/srv/SetCompliance "$REQUEST"
    sleep 3
    ros2 topic echo --once /april/compliance_status
fi

cat <<'TXT'

4. The stability analysis of the paper's identified plant (Table 1): the gains where the
   loop turns unstable, and the largest without overshoot.

$ april run april_control stability
TXT
"${RUN[@]}" april_control stability

cat <<'TXT'

5. Active sensing (docs/sensing.md): the simulator, the controller and the
   sensing server; a SenseFeature goal for the box top from a hypothesis 1 cm and a few
   degrees off. The server transfers the tool above it, approaches guarded by the
   sensors, settles the frontal pair at 5 cm (F1), turns a quarter turn (F2) and returns
   the plane with its uncertainty. The box top is at z = 0.26 m, its normal straight up.

$ april run april_sim cell_sim &
$ april run april_control compliance_controller --ros-args -p use_sim_time:=true &
$ april run april_sensing sensing_server --ros-args -p use_sim_time:=true &
$ april run april_sensing sense plane 0.625 -0.055 0.27 --direction 1 0.3 0
TXT
kill "$SIM" "$CONTROLLER" 2>/dev/null || true
wait "$SIM" "$CONTROLLER" 2>/dev/null || true
"${RUN[@]}" april_sim cell_sim --ros-args --log-level warn > /tmp/april-demo-sim.log 2>&1 &
SIM=$!
"${RUN[@]}" april_control compliance_controller --ros-args --log-level warn \
    -p use_sim_time:=true > /tmp/april-demo-controller.log 2>&1 &
CONTROLLER=$!
"${RUN[@]}" april_sensing sensing_server --ros-args --log-level warn \
    -p use_sim_time:=true > /tmp/april-demo-sensing.log 2>&1 &
SENSING=$!
trap 'kill "$SIM" "$CONTROLLER" "$SENSING" 2>/dev/null || true; wait 2>/dev/null || true' EXIT
"${RUN[@]}" april_sensing sense plane 0.625 -0.055 0.27 --direction 1 0.3 0 \
    --server-timeout 30

