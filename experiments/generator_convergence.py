"""Mesh convergence of the generator FEM (report figure): cogging force, flux linkage and ke at
one mover position, against the number of unknowns, for P1 and P2 elements.

    python experiments/generator_convergence.py [--quick] [--out docs/generator/convergence.png]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from regen_mj.generator.fem import MeshSettings, solve_position
from regen_mj.generator.geometry import initial_geometry


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three coarse levels only")
    ap.add_argument("--out", default="convergence.png")
    ap.add_argument("--replot", action="store_true", help="redraw from the JSON beside --out, no FEM")
    args = ap.parse_args(argv)
    if args.replot:
        rows = json.loads(Path(args.out).with_suffix(".json").read_text())
        _plot(rows, args.out)
        return {"rows": rows}
    g = initial_geometry()
    x, h = 0.006, 0.002
    pol = np.array(g.coil_polarity())
    scales = {2: [2.0, 1.0] if args.quick else [4.0, 2.8, 2.0, 1.4, 1.0, 0.7, 0.5],
              1: [2.0] if args.quick else [2.0, 1.4, 1.0, 0.7, 0.5]}
    rows = []
    for order, levels in scales.items():
        for s in levels:
            mesh = dataclasses.replace(MeshSettings().scaled(s), order=order)
            mid, up, down = (solve_position(g, x + d, mesh=mesh) for d in (0.0, h, -h))
            rows.append({"order": order, "scale": s, "dofs": mid.dofs, "gap_size": mesh.gap_size,
                         "force": mid.force, "linkage": float(mid.coil_flux @ pol),
                         "ke": float((up.coil_flux - down.coil_flux) @ pol / (2 * h))})
            print(rows[-1], flush=True)
    _plot(rows, args.out)
    Path(args.out).with_suffix(".json").write_text(json.dumps(rows, indent=2) + "\n")
    return {"rows": rows}


def _plot(rows: list[dict], out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ref = [r for r in rows if r["order"] == 2][-1]
    fig, ax = plt.subplots(1, 3, figsize=(11, 3.2), constrained_layout=True)
    for k, (key, label) in enumerate((("force", "cogging force F_z"), ("linkage", "flux linkage per turn"),
                                      ("ke", "ke per turn"))):
        for order, marker in ((1, "s--"), (2, "o-")):
            sel = [r for r in rows if r["order"] == order and r is not ref]
            if sel:
                err = [abs(r[key] - ref[key]) / abs(ref[key]) for r in sel]
                ax[k].loglog([r["dofs"] for r in sel], np.maximum(err, 1e-7), marker, label=f"P{order}")
        ax[k].set(xlabel="unknowns", ylabel="relative difference to finest P2", title=label)
        ax[k].grid(alpha=0.3, which="both")
        ax[k].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax[k].legend()
    fig.suptitle(f"initial design, mover at x = 6 mm (finest P2: {ref['dofs']} unknowns, "
                 f"gap elements {1e3 * ref['gap_size']:g} mm)", fontsize=9)
    fig.savefig(out, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
