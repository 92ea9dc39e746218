"""Benchmark of the generator FEM: time per position (mesh / assemble+solve), per design, and the
speed-up of the parallel study from using 1 and 2 processes.

    python experiments/generator_benchmark.py [--quick] [--out docs/generator/benchmark.json]

The machine is shared: the load average before and after is written beside the times.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from regen_mj.generator.characteristic import stroke_positions
from regen_mj.generator.fem import MeshSettings, build_mesh, solve_position
from regen_mj.generator.geometry import initial_geometry
from regen_mj.generator.materials import Materials
from regen_mj.generator.study import design, evaluate_designs


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and designs (seconds)")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    g = initial_geometry()
    repeats = 2 if args.quick else 5
    result = {"load_before": os.getloadavg(), "cpu_count": os.cpu_count()}
    solve_position(g, 0.0, mesh=MeshSettings.coarse())  # warm imports and gmsh
    for name, mesh in (("coarse", MeshSettings.coarse()), ("default", MeshSettings())):
        t_mesh, t_all = [], []
        for k in range(repeats):
            x = 0.004 * k
            t0 = time.perf_counter()
            build_mesh(g, x, mesh)
            t1 = time.perf_counter()
            r = solve_position(g, x, mesh=mesh)
            t2 = time.perf_counter()
            t_mesh.append(t1 - t0)
            t_all.append(t2 - t1)
        result[f"position_{name}"] = {"seconds": float(np.median(t_all)), "mesh_seconds": float(np.median(t_mesh)),
                                      "dofs": r.dofs}
    positions = stroke_positions(5 if args.quick else 17)
    designs = [design(np.array([h, 0.020, 0.018])) for h in np.linspace(0.0055, 0.0085, 2 if args.quick else 4)]
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            evaluate_designs(designs, positions, mesh=MeshSettings.coarse(), materials=Materials(),
                             cache=Path(tmp), workers=workers)
            result[f"designs_{workers}_process"] = time.perf_counter() - t0
    result["designs"] = len(designs)
    result["positions_per_design"] = len(positions)
    result["seconds_per_design_1_process"] = result["designs_1_process"] / len(designs)
    result["speedup_2_processes"] = result["designs_1_process"] / result["designs_2_process"]
    result["load_after"] = os.getloadavg()
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return result


if __name__ == "__main__":
    main()
