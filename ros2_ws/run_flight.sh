#!/usr/bin/env bash
# The whole pipeline on DDS: plan a structure, fly it in the simulator, record a bag, inspect it.
#
#   bash ros2_ws/bootstrap.sh && bash ros2_ws/run_flight.sh [INVENTORY] [TRAJECTORY] [SECONDS] \
#       [TIME_MODE]
#
# Starts the installed planner_node, simulator_node (TIME_MODE lockstep, the default:
# deterministic, as fast as the controller answers; or realtime: paced by the wall clock),
# controller_node (TRAJECTORY: hover | circle | six_dof, default six_dof; on the simulator's
# /clock, use_sim_time, in both modes, so every stamp it writes -- the failsafe's too -- is in
# the simulator's time) and recorder, as `ros2 run` would; plans INVENTORY (default five_equal)
# with `modquad-plan --service`, which publishes /flight_structure to the simulator and the
# controller; lets the structure fly for SECONDS of wall time (default 10); stops every node with
# SIGINT (the bag is closed cleanly) and runs `modquad-inspect` on the bag in ros2_ws/flight/
# (MODQUAD_FLIGHT_DIR: another directory). DDS stays on this machine. Open the bag in Foxglove
# with docs/foxglove/modquad.json (README).
set -eo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck disable=SC1091
source "$WS/session.sh"
modquad_session run_flight.sh "${MODQUAD_DEMO_DOMAIN_ID:-}"

INVENTORY="${1:-five_equal}"
TRAJECTORY="${2:-six_dof}"
SECONDS_TO_FLY="${3:-10}"
TIME_MODE="${4:-lockstep}"
case "$TRAJECTORY" in hover|circle|six_dof) ;; *) echo "run_flight.sh: trajectory must be hover, circle or six_dof" >&2; exit 2;; esac
case "$TIME_MODE" in lockstep|realtime) ;; *) echo "run_flight.sh: time mode must be lockstep or realtime" >&2; exit 2;; esac
OUT="${MODQUAD_FLIGHT_DIR:-$WS/flight}"
mkdir -p "$OUT"
BAG="$OUT/bag_$(date +%Y%m%d_%H%M%S)"
share() { echo "$WS/install/$1/share/$1/config/$2"; }
exe() { echo "$WS/install/$1/lib/$1/$2"; }

# Overrides go in params files: a /** params file (control.yaml) makes this rcl drop -p overrides.
cat > "$OUT/overrides.yaml" <<YAML
simulator_node:
  ros__parameters:
    time_mode: $TIME_MODE
controller_node:
  ros__parameters:
    trajectory: $TRAJECTORY
    use_sim_time: true
YAML

pids=()
start() {  # name, executable, args...
    local name=$1; shift
    "$@" >"$OUT/$name.log" 2>&1 &
    pids+=($!)
}
stop_all() {
    for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do
        for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$pid" 2>/dev/null || true
    done
}
trap stop_all EXIT

echo "run_flight.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, logs in $OUT"
start recorder "$(exe modquad_sim recorder)" --ros-args -p "output:=$BAG"
start planner_node "$(exe modquad_opt planner_node)" --ros-args --params-file "$(share modquad_opt planner.yaml)"
start simulator_node "$(exe modquad_sim simulator_node)" --ros-args \
    --params-file "$(share modquad_bringup control.yaml)" --params-file "$(share modquad_sim simulator.yaml)" \
    --params-file "$OUT/overrides.yaml"
start controller_node "$(exe modquad_ctrl controller_node)" --ros-args \
    --params-file "$(share modquad_bringup control.yaml)" --params-file "$(share modquad_ctrl controller.yaml)" \
    --params-file "$OUT/overrides.yaml"

modquad-plan --service "$INVENTORY" --quiet --output "$OUT/plan.json"
echo "run_flight.sh: flying '$TRAJECTORY' for $SECONDS_TO_FLY s (wall) in $TIME_MODE ..."
sleep "$SECONDS_TO_FLY"
stop_all
trap - EXIT
modquad-inspect "$BAG"
