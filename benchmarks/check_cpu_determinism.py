"""Seeded GA1 plans across CPU feature sets: the same or not (issue 18; a measurement, no fix).

Runs GA1 on case1 (seeds given) in a subprocess with numpy's SIMD dispatch as this CPU offers it,
and again with the AVX2 / AVX-512 targets disabled (``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS
on an older core type (``OPENBLAS_CORETYPE``); prints the dispatch targets each process really
ran with (numpy's runtime report: a row whose targets did not change shows nothing), the
generations and the final fitness. A difference means the seeded trajectory depends on the
CPU.

    python benchmarks/check_cpu_determinism.py [--seeds 1 2 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = """
import json, sys
import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
from modquad_common.inventory import load_inventory
from modquad_opt.planner import plan, PlannerSettings
result = plan(load_inventory("case1"), PlannerSettings(method="ga1", seed=int(sys.argv[1])))
print(json.dumps({
    "targets": [k for k in __cpu_dispatch__ if __cpu_features__.get(k)],
    "generations": result.generations,
    "fitness": result.fitness,
    "cells": np.asarray(result.structure.cells).tolist(),
}))
"""

#: The reduced feature set: numpy's AVX2 (X86_V3) and AVX-512 targets off, OpenBLAS on Sandybridge.
REDUCED = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Sandybridge",
}


def run(seed: int, extra: dict[str, str]) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **extra)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(seed)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args()
    print("| seed | feature set | numpy targets | generations | fitness | same plan |")
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        native = run(seed, {})
        reduced = run(seed, REDUCED)
        for name, result in (("native", native), ("AVX2/AVX-512 off", reduced)):
            same = result["fitness"] == native["fitness"] and result["cells"] == native["cells"]
            print(
                f"| {seed} | {name} | {', '.join(result['targets']) or 'baseline'} | "
                f"{result['generations']} | {result['fitness']!r} | {'yes' if same else 'NO'} |"
            )


if __name__ == "__main__":
    main()
