#!/usr/bin/env bash
# Run the modquad test suite in the bootstrapped workspace.
#
#   bash ros2_ws/bootstrap.sh && bash ros2_ws/run_tests.sh [extra pytest args]
#
# Runs `python -m pytest -q` over the package test dirs and tests/ (those that exist), with
# LOCALHOST-only DDS discovery and a ROS_DOMAIN_ID of its own (1..100, from the PID; override
# with MODQUAD_TEST_DOMAIN_ID). MODQUAD_TEST_PATHS="a b" replaces the default test paths.
# The full run (no arguments, no MODQUAD_TEST_PATHS) then runs the lint gate ros2_ws/lint.sh;
# MODQUAD_LINT=on runs it with a targeted run too, MODQUAD_LINT=off skips it and deselects the
# lint tests (pytest -m "not linter").
# Exits non-zero on any failure (a test or the lint gate), and also when pytest collected no
# test (pytest exit code 5).
set -eo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$WS")"

# shellcheck disable=SC1091
source "$WS/session.sh"
modquad_session run_tests.sh "${MODQUAD_TEST_DOMAIN_ID:-}"

cd "$REPO"
paths=()
if [ -n "${MODQUAD_TEST_PATHS:-}" ]; then
    read -r -a paths <<< "$MODQUAD_TEST_PATHS"
else
    for d in src/modquad_common/test src/modquad_opt/test src/modquad_sim/test src/modquad_ctrl/test src/modquad_bringup/test tests; do
        [ -d "$d" ] && paths+=("$d")
    done
fi
if [ "${#paths[@]}" -eq 0 ]; then
    echo "run_tests.sh: no test directories found" >&2
    exit 1
fi
lint="${MODQUAD_LINT:-auto}"
if [ "$lint" = auto ]; then
    if [ "$#" -eq 0 ] && [ -z "${MODQUAD_TEST_PATHS:-}" ]; then lint=on; else lint=off; fi
fi
marker=()
if [ "${MODQUAD_LINT:-auto}" = off ]; then
    marker=(-m "not linter")
    echo "run_tests.sh: MODQUAD_LINT=off: lint gate and lint tests SKIPPED" >&2
fi

echo "run_tests.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE python=$(python -c 'import sys; print(sys.version.split()[0])')"
echo "run_tests.sh: python -m pytest -q ${paths[*]} ${marker[*]} $*"
set +e
python -m pytest -q "${paths[@]}" "${marker[@]}" "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "run_tests.sh: FAILED: pytest collected no tests (exit code 5)" >&2
    exit 5
fi
if [ "$lint" = on ]; then
    if ! bash "$WS/lint.sh"; then
        echo "run_tests.sh: FAILED: the lint gate (ros2_ws/lint.sh) found problems" >&2
        [ "$rc" -ne 0 ] || rc=1
    fi
fi
exit "$rc"
