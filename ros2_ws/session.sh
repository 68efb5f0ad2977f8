# Sourced by the run_*.sh scripts (not run): the built workspace with LOCALHOST-only DDS discovery
# on a ROS_DOMAIN_ID of the caller's own.
#   WS=<this directory>; source "$WS/session.sh"; modquad_session SCRIPT_NAME [DOMAIN_ID]

modquad_session() {  # script name, domain id ("" = derived from the script's PID)
    [ -f "$WS/env.sh" ] || { echo "$1: $WS/env.sh missing: run bash ros2_ws/bootstrap.sh first" >&2; exit 2; }
    # shellcheck disable=SC1091
    source "$WS/env.sh"
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    # Domain IDs 1..100 are valid for every participant count on Linux; 0 is the default domain
    # other ROS users on the machine may be on.
    export ROS_DOMAIN_ID="${2:-$(( 1 + $$ % 100 ))}"
}
