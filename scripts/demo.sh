#!/usr/bin/env bash
# make demo: the whole cell recognizes one object (april_bringup demo), then says where
# its pictures and its record are. SEED picks the object and its place; OUT the folder.
set -euo pipefail
if command -v april >/dev/null 2>&1; then RUN=(april run); else RUN=(ros2 run); fi
seed=${SEED:-1}
out=${OUT:-april-demo-$seed}
echo "\$ ${RUN[*]} april_bringup demo --seed $seed --out $out"
exec "${RUN[@]}" april_bringup demo --seed "$seed" --out "$out" --ros-args --log-level warn
