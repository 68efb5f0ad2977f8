#!/usr/bin/env bash
# Run the modquad test suite in the bootstrapped workspace.
#
#   bash ros2_ws/bootstrap.sh && bash ros2_ws/run_tests.sh [extra pytest args]
#
# Runs `python -m pytest -q` over the package test dirs and tests/ (those that exist), with
# LOCALHOST-only DDS discovery, on MODQUAD_TEST_WORKERS pytest-xdist workers (default: the CPU
# count; 1 = one process, no xdist). Each worker has a ROS_DOMAIN_ID of its own: the run takes a
# block of as many domains as workers, base..base+N-1 (base from the PID, an aligned block in
# 1..100; override with MODQUAD_TEST_DOMAIN_ID=base), and worker K runs on base + K (conftest.py
# at the repository root), so the node tests of two workers never see each other.
# Work is handed out a test module at a time (--dist loadscope: a module's node fixtures start
# once) in collection order, where conftest.py puts the modules with a slow test first.
# MODQUAD_TEST_PATHS="a b" replaces the default test paths.
# The full run (no arguments, no MODQUAD_TEST_PATHS) then runs the lint gate ros2_ws/lint.sh;
# MODQUAD_LINT=on runs it with a targeted run too, MODQUAD_LINT=off skips it and deselects the
# lint tests (pytest -m "not linter").
# Exits non-zero on any failure (a test or the lint gate), and also when pytest collected no
# test (pytest exit code 5).
set -eo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$WS")"

workers="${MODQUAD_TEST_WORKERS:-$(nproc 2>/dev/null || echo 1)}"
if ! [[ "$workers" =~ ^[1-9][0-9]*$ ]] || [ "$workers" -gt 50 ]; then
    echo "run_tests.sh: MODQUAD_TEST_WORKERS must be 1..50, got '$workers'" >&2
    exit 2
fi
# An aligned block of $workers domains in 1..100: two runs share all their domains or none.
base="${MODQUAD_TEST_DOMAIN_ID:-$(( 1 + ($$ % (100 / workers)) * workers ))}"

# shellcheck disable=SC1091
source "$WS/session.sh"
modquad_session run_tests.sh "$base"
export MODQUAD_TEST_DOMAIN_BASE="$ROS_DOMAIN_ID"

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
parallel=()
domains="$ROS_DOMAIN_ID"
if [ "$workers" -gt 1 ]; then
    parallel=(-n "$workers" --dist loadscope --no-loadscope-reorder)
    domains="$ROS_DOMAIN_ID..$(( ROS_DOMAIN_ID + workers - 1 )) (one per worker)"
fi

echo "run_tests.sh: ROS_DOMAIN_ID=$domains ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE python=$(python -c 'import sys; print(sys.version.split()[0])') workers=$workers"
echo "run_tests.sh: python -m pytest -q ${paths[*]} ${parallel[*]} ${marker[*]} $*"
set +e
python -m pytest -q "${paths[@]}" "${parallel[@]}" "${marker[@]}" "$@"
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
