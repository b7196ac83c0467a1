#!/usr/bin/env bash
# make demo: the whole cell recognizes one object (april_bringup demo), then says where
# its pictures and its record are. SEED picks the object and its place; MODEL, when set,
# the object's model (any of the library's); OUT the folder.
set -euo pipefail
if command -v april >/dev/null 2>&1; then RUN=(april run); else RUN=(ros2 run); fi
seed=${SEED:-1}
out=${OUT:-april-demo-$seed}
model=()
if [ -n "${MODEL:-}" ]; then model=(--model "$MODEL"); fi
echo "\$ ${RUN[*]} april_bringup demo --seed $seed ${model[*]} --out $out"
exec "${RUN[@]}" april_bringup demo --seed "$seed" "${model[@]}" --out "$out" \
    --ros-args --log-level warn
