#!/usr/bin/env bash
# make demo: the whole cell recognizes one object (april_bringup demo), then says where
# its pictures and its record are. SEED picks the object and its place; MODEL, when set,
# the object's model (any of the library's); SCENE, when set, a scene of several objects
# instead (a file, or april_bringup's three_lookalikes or a study scene); OUT the folder.
set -euo pipefail
if command -v april >/dev/null 2>&1; then RUN=(april run); else RUN=(ros2 run); fi
seed=${SEED:-1}
out=${OUT:-april-demo-$seed}
model=()
if [ -n "${MODEL:-}" ]; then model=(--model "$MODEL"); fi
if [ -n "${SCENE:-}" ]; then model=(--scene "$SCENE"); fi
echo "\$ ${RUN[*]} april_bringup demo --seed $seed ${model[*]} --out $out"
exec "${RUN[@]}" april_bringup demo --seed "$seed" "${model[@]}" --out "$out" \
    --ros-args --log-level warn
