#!/usr/bin/env bash
# The lint gate of modquad (run by run_tests.sh, so CI runs it); configuration in pyproject.toml.
#
#   bash ros2_ws/lint.sh          # after bootstrap.sh; exits non-zero when any check fails
#
# 1. ruff check            (E, F, W, B, UP, I, D; line length 99 as ament_flake8)
# 2. ruff format --check   (the one formatter; this script never rewrites a file)
# 3. mypy                  on the pure cores (pyproject.toml [tool.mypy] skips the ROS boundary)
# 4. pylint duplicate-code (min-similarity-lines 6; setup.py and the ament lint tests exempt)
# Every check runs even when an earlier one failed; a summary line per check comes last.
set -uo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$WS")"
VENV_BIN="$WS/.venv/bin"
cd "$REPO"

tool() {  # the venv's copy of a tool, else one on PATH
    if [ -x "$VENV_BIN/$1" ]; then echo "$VENV_BIN/$1"; else command -v "$1" || echo "$1"; fi
}

# The Python files of the repository (not the workspace's venv, build or install trees).
mapfile -t python_files < <(
    find src tests benchmarks -name '*.py' -not -path '*/__pycache__/*' | LC_ALL=C sort
)
mapfile -t duplicate_scope < <(
    printf '%s\n' "${python_files[@]}" \
        | grep -Ev '/(setup|test_[a-z]*_flake8|test_[a-z]*_pep257)\.py$'
)
mapfile -t core_dirs < <(
    for d in src/*/modquad_*; do [ -f "$d/__init__.py" ] && echo "$d"; done
)

results=()
failed=0
check() {  # name, command...
    local name=$1; shift
    echo "lint.sh: --- $name: $*" | cut -c1-200
    if "$@"; then
        results+=("PASS  $name")
    else
        results+=("FAIL  $name")
        failed=1
    fi
}

check "ruff check" "$(tool ruff)" check --no-fix --output-format=concise .
check "ruff format" "$(tool ruff)" format --check .
check "mypy (cores)" "$(tool mypy)" "${core_dirs[@]}"
check "duplicate code" "$(tool pylint)" --rcfile=pyproject.toml --disable=all \
    --enable=duplicate-code --score=n "${duplicate_scope[@]}"

echo "lint.sh: summary"
printf 'lint.sh:   %s\n' "${results[@]}"
if [ "$failed" -ne 0 ]; then
    echo "lint.sh: FAILED (see above; ruff check --fix and ruff format fix most findings)" >&2
    exit 1
fi
echo "lint.sh: all checks passed"
