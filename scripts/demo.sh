#!/usr/bin/env bash
# make demo: runs what exists of the cell and says what it shows.
set -euo pipefail
echo "APRIL demo: the cell (simulator, controller, sensing server) is not built yet."
echo "What exists: the workspace, the interfaces and the april command."
echo
for pkg in april_interfaces april_sim april_control april_sensing; do
    echo "package $pkg: $(python -c "from ament_index_python import get_package_prefix as g; print(g('$pkg'))")"
done
echo
echo "Interfaces of april_interfaces, with their fields:"
python - <<'PY'
from april_interfaces import action, msg, srv
for module in (msg, srv, action):
    for name in sorted(n for n in dir(module) if n[0].isupper() and "_" not in n):
        print(f"  april_interfaces/{module.__name__.split('.')[-1]}/{name}")
PY
