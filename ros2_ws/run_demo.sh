#!/usr/bin/env bash
# The main job: plan a shipped inventory through the running /plan_structure service and show it.
#
#   bash ros2_ws/bootstrap.sh && bash ros2_ws/run_demo.sh [INVENTORY] [modquad-plan options]
#
# Starts the installed planner_node (as `ros2 run modquad_opt planner_node` would) with its
# config/planner.yaml, calls /plan_structure with `modquad-plan --service` (the path for users
# without the ros2 CLI), prints the structure, writes it to ros2_ws/demo/plan.json and
# ros2_ws/demo/plan.png, and stops the node. DDS stays on this machine (LOCALHOST discovery) on a
# domain of its own (MODQUAD_DEMO_DOMAIN_ID, default derived from the PID).
set -eo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck disable=SC1091
source "$WS/session.sh"
modquad_session run_demo.sh "${MODQUAD_DEMO_DOMAIN_ID:-}"

INVENTORY="${1:-case1}"
shift || true
OUT="$WS/demo"
mkdir -p "$OUT"
NODE="$WS/install/modquad_opt/lib/modquad_opt/planner_node"
CONFIG="$WS/install/modquad_opt/share/modquad_opt/config/planner.yaml"
[ -x "$NODE" ] || { echo "run_demo.sh: $NODE not built: run bash ros2_ws/bootstrap.sh" >&2; exit 2; }

echo "run_demo.sh: starting planner_node (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, log: $OUT/planner_node.log)"
"$NODE" --ros-args --params-file "$CONFIG" >"$OUT/planner_node.log" 2>&1 &
node_pid=$!
stop_node() {
    if kill -0 "$node_pid" 2>/dev/null; then
        kill -INT "$node_pid" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "$node_pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$node_pid" 2>/dev/null || true
    fi
}
trap stop_node EXIT

echo "run_demo.sh: modquad-plan --service $INVENTORY --output $OUT/plan.json --plot $OUT/plan.png $*"
modquad-plan --service "$INVENTORY" --timeout 120 --output "$OUT/plan.json" --plot "$OUT/plan.png" "$@"
