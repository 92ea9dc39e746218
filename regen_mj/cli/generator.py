"""``regen-mj generator fem|study``: the linear generator's FEM and design study.

The parser is built without importing gmsh or scikit-fem; they load when a command runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from .options import integer_at_least, positive
from ..params import ParameterError

MESHES = ("coarse", "default", "fine")
IRON_NAMES = ("1010",)  # keys of materials.IRON_CURVES (kept here so the parser imports no numpy)
DESIGNS = ("initial", "optimised", "initial-tipped")
CALIBRATE_ON = ("prototype", "design")  # characteristic.CALIBRATION_TARGETS (no numpy at parse time)


def _finite(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: accepted is a finite number")
    return value


def add_parser(sub) -> None:
    """Register ``generator`` and its sub-commands on the top-level subparsers `sub`."""
    gen = sub.add_parser("generator", help="tubular linear generator: axisymmetric FEM and design study")
    gsub = gen.add_subparsers(dest="generator_command", required=True, parser_class=type(gen))

    fem = gsub.add_parser("fem", help="ke(x), cogging F_c(x) and no-load power of one design (FEM)")
    fem.add_argument("--design", metavar="NAME|FILE", help="initial (Table 1, the default), optimised "
                     "(Table 5, the paper's optimised design, which the prototype was built to), "
                     "initial-tipped (Table 1 with 3 mm tooth tips leaving 4 mm slot openings) or a "
                     "design TOML with a [generator] table")
    fem.add_argument("--positions", type=integer_at_least(5), default=17,
                     help="mover positions across the +-40 mm stroke (default 17, as the study)")
    fem.add_argument("--mesh", choices=MESHES, default="default", help="mesh level (default: default)")
    fem.add_argument("--turns", type=positive, default=None,
                     help="turns per coil; default: identified with the rest offset from the two "
                          "bench EMF points (see --calibrate-on)")
    fem.add_argument("--rest-offset", type=_finite, default=None, metavar="X",
                     help="mover's rest position relative to the stator centre [m]; default: "
                          "identified with the turns (with --turns and no --rest-offset: 0)")
    fem.add_argument("--calibrate-on", choices=CALIBRATE_ON, default="prototype",
                     help="geometry whose FEM EMF is fitted to the bench: prototype (the default: the "
                          "paper's optimised magnets, Table 5, in this design's stator, same iron) or "
                          "design (this design itself)")
    fem.add_argument("--iron", choices=("linear",) + tuple(IRON_NAMES), default="linear",
                     help="stator steel: linear (mu_r 1000, the default) or a B-H curve "
                          "(1010: FEMM 4.2's 1010 steel; Newton iterations)")
    fem.add_argument("--json", action="store_true", help="print one JSON object")
    fem.add_argument("--plot", metavar="FILE", help="write ke(x), power and F_c(x) (PNG, SVG, PDF)")
    fem.add_argument("--out", metavar="FILE", help="write a generator file (TOML: the design, its "
                     "winding and its ke/cogging tables over the rest offset +-60 mm, so extra "
                     "positions beyond the stroke) for regen-mj run --generator FILE")
    fem.add_argument("--force", action="store_true", help="overwrite existing --out / --plot files")

    study = gsub.add_parser("study", help="LHS + FEM + MLP surrogate + NSGA-II (paper section 3)")
    study.add_argument("--quick", action="store_true", help="test-suite size (12 samples, 5 positions, coarse mesh)")
    study.add_argument("--seed", type=integer_at_least(0), required=True, help="one seed for everything")
    study.add_argument("--out", metavar="DIR", required=True, help="output folder (holds the FEM cache)")
    study.add_argument("--workers", type=integer_at_least(0), default=0, help="processes (default: all cores)")
    study.add_argument("--dask", metavar="ADDRESS", default=None,
                       help="run the FEM on a Dask cluster: local:N or tcp://HOST:PORT (docs/sweep.md)")
    study.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def _design(text: str | None):
    from ..generator.geometry import initial_geometry, initial_tipped_geometry, load_geometry, prototype_geometry

    if text is None or text == "initial":
        return initial_geometry()
    if text == "optimised":
        return prototype_geometry()
    if text == "initial-tipped":
        return initial_tipped_geometry()
    return load_geometry(text)


def _materials(name: str):
    from ..generator.materials import IRON_CURVES, Materials

    return Materials() if name == "linear" else Materials(iron_curve=IRON_CURVES[name])


def fem_command_line(args: argparse.Namespace) -> str:
    """The `regen-mj generator fem` command that reproduces ``args`` (for a file's header)."""
    parts = ["regen-mj generator fem"]
    if args.design:
        parts.append(f"--design {args.design}")
    parts.append(f"--positions {args.positions} --mesh {args.mesh}")
    if args.iron != "linear":
        parts.append(f"--iron {args.iron}")
    if getattr(args, "calibrate_on", "prototype") != "prototype":
        parts.append(f"--calibrate-on {args.calibrate_on}")
    if args.turns is not None:
        parts.append(f"--turns {args.turns:g}")
    if args.rest_offset is not None:
        parts.append(f"--rest-offset {args.rest_offset:g}")
    if args.out:
        parts.append(f"--out {args.out}")
    return " ".join(parts)


def _mesh(name: str):
    from ..generator.fem import MeshSettings

    return {"coarse": MeshSettings.coarse(), "default": MeshSettings(), "fine": MeshSettings.fine()}[name]


def cmd_fem(args: argparse.Namespace) -> int:
    import numpy as np

    from ..files import check_input_file, check_output_file
    from ..generator.characteristic import (calibration_geometry, characterise, identify_winding, merge, metrics,
                                 stroke_positions)
    from ..generator.fem import check_position, domain, winding_inductance

    if args.design and args.design not in DESIGNS:
        check_input_file(args.design, "--design")  # a FIFO or a folder: one line, no hang
    geometry = _design(args.design)
    materials = _materials(args.iron)
    if args.plot is not None:
        check_output_file(args.plot, "--plot", (".png", ".svg", ".pdf"), force=args.force)
    if args.out is not None:
        if Path(args.out).suffix.lower() != ".toml":
            raise ParameterError(f"--out {args.out!r}: accepted is a .toml file")
        check_output_file(args.out, "--out", (".toml",), force=args.force)
    from ..progress import Progress

    mesh = _mesh(args.mesh)
    positions = stroke_positions(args.positions)
    if args.rest_offset is not None:
        check_position(geometry, mesh, args.rest_offset)
    start = time.perf_counter()
    from ..generator.tables import SUSPENSION_SPAN, extended_positions

    _, zmax = domain(geometry, mesh)
    limit = zmax - geometry.mover_length / 2 - 0.005  # check_position's bound

    def extra_positions(rest: float) -> list[float]:
        """Positions beyond the stroke that `--out` solves: out to |rest| + 60 mm, same spacing."""
        wanted = extended_positions(positions, abs(rest) + SUSPENSION_SPAN)
        return [x for x in wanted if abs(x) <= limit + 1e-12 and not np.any(np.isclose(x, positions))]

    target = calibration_geometry(geometry, args.calibrate_on) if args.turns is None else None
    proto_too = target is not None and target != geometry  # a second FEM for the calibration
    guess = args.rest_offset if args.rest_offset is not None else 0.010  # the bar's estimate only
    total = len(positions) * (2 if proto_too else 1) + (len(extra_positions(guess)) if args.out else 0)
    bar = Progress(f"generator fem ({args.mesh} mesh)", total, unit="positions")
    with bar:
        char = characterise(geometry, positions, mesh=mesh, materials=materials, progress=bar.update)
        calibration = None
        if args.turns is None:
            if proto_too:
                bar.update(0, label="prototype (winding calibration)")
            calibration, _, target = identify_winding(
                geometry, positions, on=args.calibrate_on, materials=materials, mesh=mesh,
                design_char=char, rest_offset=args.rest_offset, progress=bar.update)
            turns, rest_offset = calibration.turns, calibration.rest_offset
        else:
            turns = args.turns
            rest_offset = 0.0 if args.rest_offset is None else args.rest_offset
        wide = char
        extra = extra_positions(rest_offset) if args.out is not None else []
        if extra:  # the file's tables run on to the rest offset +-60 mm
            bar.update(0, label="positions beyond the stroke")
            wide = merge(char, characterise(geometry, np.array(extra), mesh=mesh, materials=materials,
                                            progress=bar.update))
        bar.update(0, label="winding inductance")
        inductance = winding_inductance(geometry, turns, x=rest_offset, materials=materials, mesh=mesh)
    wall = time.perf_counter() - start
    result = metrics(char, turns)
    result.update({
        "geometry": geometry.to_dict(),
        "stroke": geometry.stroke,
        "iron": args.iron,
        "calibration": calibration.to_dict() if calibration else None,
        "calibrate_on": args.calibrate_on if calibration else None,
        "calibration_geometry": target.to_dict() if calibration else None,
        "rest_offset": rest_offset,
        "ke_rest": float(turns * char.ke_per_turn(rest_offset)),
        "inductance": inductance["inductance"],
        "inductance_energy": inductance["inductance_energy"],
        "positions": char.positions.tolist(),
        "ke": (turns * char.ke_per_turn(char.positions)).tolist(),
        "cogging": char.force.tolist(),
        "wall_seconds": wall,
    })
    if args.out is not None:
        from ..generator.tables import generator_file_text

        mesh_text = f"{args.mesh} ({dataclasses.asdict(mesh)})"
        header = (f"{_design_title(args.design)}\n"
                  f"FEM: {args.mesh} mesh, {args.iron} iron, {len(wide.positions)} positions "
                  f"{1e3 * wide.positions[0]:.4g} to {1e3 * wide.positions[-1]:.4g} mm; "
                  f"winding {turns:.2f} turns/coil, rest offset {1e3 * rest_offset:.3f} mm"
                  + (f" (identified from the bench EMF on {_calibration_title(args.calibrate_on, target == geometry)})"
                     if calibration else "")
                  + f", L_g {inductance['inductance']:.4g} H\nRegenerate: {fem_command_line(args)}")
        text = generator_file_text(geometry, wide, turns, calibration=calibration,
                                   calibrated_on=(_calibration_title(args.calibrate_on, target == geometry)
                                                  if calibration else ""),
                                   rest_offset=rest_offset, inductance=inductance, mesh=mesh_text,
                                   header=header,
                                   samples=int(round((wide.positions[-1] - wide.positions[0]) / 0.5e-3)) + 1,
                                   metrics={k: v for k, v in result.items() if k in (
                                       "ke_peak", "ke_rms", "ke_centre", "ke_rest", "cogging_peak",
                                       "power_noload", "iron_b_max")})
        from ..files import write_atomic

        # An exclusive temporary, then a rename: never half a file under the name, never through
        # a planted symlink, and never over a file that appeared meanwhile without --force.
        write_atomic(args.out, text.encode("utf-8"), overwrite=args.force)
    if args.plot:
        from ..generator.plots import plot_characteristic

        plot_characteristic(Path(args.plot), {args.design or "initial (Table 1)": char}, turns)
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        print(f"design: h_m {1e3 * geometry.magnet_thickness:.2f} mm, tau_mz "
              f"{1e3 * geometry.axial_magnet_length:.2f} mm, tau_mr {1e3 * geometry.radial_magnet_length:.2f} mm, "
              f"stroke S {1e3 * geometry.stroke:.1f} mm; {len(wide.positions)} positions in {wall:.1f} s")
        if calibration:
            print(f"winding: {turns:.1f} turns/coil, rest offset {1e3 * rest_offset:.2f} mm, identified "
                  f"from the bench EMF {calibration.bench_emf} V -> model "
                  f"{tuple(round(v, 3) for v in calibration.model_emf)} V")
        print(f"{'inductance':>14}  {inductance['inductance']:.4g} H (energy method "
              f"{inductance['inductance_energy']:.4g} H)")
        for key, unit in (("ke_peak", "V s/m"), ("ke_rms", "V s/m"), ("ke_rest", "V s/m"),
                          ("cogging_peak", "N"), ("power_noload", "W")):
            print(f"{key:>14}  {result[key]:.4g} {unit}")
    return 0


def _calibration_title(on: str, same: bool) -> str:
    """What the winding was calibrated on, for a file's header."""
    if on == "design":
        return "this design itself"
    return ("the prototype (the paper's optimised design, Table 5)" if same else
            "the prototype: the paper's optimised magnets (Table 5) in this design's stator and iron")


def _design_title(design: str | None) -> str:
    if design in (None, "initial"):
        return "The paper's initial generator design (Table 1; Table 5 'Initial')."
    if design == "optimised":
        return ("The paper's optimised generator design (Table 5: h_m 9.0, tau_mr 22.2, tau_mz 13.0 mm), "
                "which the prototype was built to.")
    if design == "initial-tipped":
        return ("The paper's initial generator design (Table 1) with 3 mm tooth tips leaving 4 mm slot "
                "openings (assumed: the paper draws none).")
    return f"Generator design {design}."


def cmd_study(args: argparse.Namespace) -> int:
    from ..generator.study import StudySettings, run_study

    from ..files import check_output_dir

    # The folder holds the FEM cache: an earlier study's folder is reused (that is the cache's
    # point), a folder of other files is refused.
    out = check_output_dir(args.out, "--out", command="regen-mj generator study",
                           marker=("study.json", "cache", "samples.csv"), force=True)
    settings = StudySettings.quick() if args.quick else StudySettings()
    if args.dask is not None:
        from ..distributed import parse_address

        parse_address(args.dask)  # before any work
    settings = dataclasses.replace(settings, workers=args.workers, dask=args.dask)
    from ..progress import Progress

    bar: dict[str, Progress] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if stage not in bar:
            bar[stage] = Progress(f"generator study: {stage}", total, unit="designs")
        bar[stage].set(done)
        if done >= total:
            bar[stage].close()

    summary = run_study(out, seed=args.seed, settings=settings, progress=progress)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        s = summary["surrogate"]
        print(summary["run"])
        print(f"surrogate (test set): power R2 {s['power_noload']['r2']:.4f} RMSE "
              f"{s['power_noload']['rmse']:.3g} W; cogging R2 {s['cogging_peak']['r2']:.4f} RMSE "
              f"{s['cogging_peak']['rmse']:.3g} N")
        ini = summary["initial"]
        print(f"initial: {ini['power_noload']:.1f} W, {ini['cogging_peak']:.1f} N")
        for name, entry in summary["points"].items():
            line = (f"{name}: h_m {1e3 * entry['design']['magnet_thickness']:.2f}, tau_mz "
                    f"{1e3 * entry['design']['axial_magnet_length']:.2f}, tau_mr "
                    f"{1e3 * entry['design']['radial_magnet_length']:.2f} mm; surrogate "
                    f"{entry['surrogate']['power_noload']:.1f} W, {entry['surrogate']['cogging_peak']:.1f} N")
            if "fem" in entry:
                line += f"; FEM {entry['fem']['power_noload']:.1f} W, {entry['fem']['cogging_peak']:.1f} N"
            print(line)
        if summary["quick"]:
            print("quick run: a test of the pipeline, not the study's numbers (omit --quick)")
        print(f"wrote {out}/: samples.csv, surrogate.json, pareto.csv, chosen_design.toml, study.json, figures")
    return 0


# What each generator sub-command imports beyond the core install (the `generator` extra).
GENERATOR_MODULES = {"fem": ("skfem", "gmsh"), "study": ("skfem", "gmsh", "sklearn")}


def _require_generator_extra(command: str) -> None:
    import importlib.util

    missing = []
    for module in GENERATOR_MODULES.get(command, ()):
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            missing.append(module)
    if missing:
        raise ParameterError(f"regen-mj generator needs the generator extra: pip install 'regen-mj[generator]' "
                             f"(missing: {', '.join(missing)})")


def cmd(args: argparse.Namespace) -> int:
    _require_generator_extra(args.generator_command)
    return {"fem": cmd_fem, "study": cmd_study}[args.generator_command](args)
