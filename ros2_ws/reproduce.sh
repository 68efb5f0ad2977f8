#!/usr/bin/env bash
# The paper's evaluation by one command: writes docs/results.md, docs/results/*.png and the raw
# data docs/results/{flights,structures}.csv (+ .schema.json).
#
#   bash ros2_ws/bootstrap.sh && bash ros2_ws/reproduce.sh [--quick] [--output-dir DIR]
#       [--jobs N | --scheduler local:N | --scheduler tcp://HOST:PORT] [--render PICKLE]
#
# Runs python -m modquad_bringup.evaluation.reproduce in the bootstrapped workspace (no ROS graph:
# the flights use the ROS-free closed loop). A relative --output-dir is taken from the caller's
# working directory (default: the repo's docs/). --scheduler runs the flights and Fig. 7 on Dask
# distributed (optional extra: pip install --no-deps -r ros2_ws/requirements-cluster.txt); the
# default is --jobs local processes. The wall/CPU time and load of a run are printed at the top of
# the document it writes. One BLAS thread: the planners' products are skinny and a threaded BLAS
# only contends on 2 cores.
set -eo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$WS")"
if [ ! -f "$WS/env.sh" ]; then
    echo "reproduce.sh: $WS/env.sh missing: run bash ros2_ws/bootstrap.sh first" >&2
    exit 2
fi
# shellcheck disable=SC1091
source "$WS/env.sh"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 MPLBACKEND=Agg
start=$(date +%s)
# No cd: a relative --output-dir is the caller's (the default is the repo's docs/, and a later
# --output-dir in "$@" wins).
python -m modquad_bringup.evaluation.reproduce --output-dir "$REPO/docs" "$@"
echo "reproduce.sh: done in $(( $(date +%s) - start )) s"
