"""The 3D check of the face's sections: the pair solved by ccx as a 3D body across the
face (engines/face_3d.py) against the sections of `gearwear face` at the same positions.

Items (the frictionless seed: the 3D contact is frictionless, and the sections carry
friction only in their normal load):
- aligned: the seed at C, the 3D body with z held everywhere (the sections' own plane
  strain: the deck's check) and free (what the free face ends add);
- misaligned: the seed misaligned by 20 um at the positions nearest B, C and D;
- crowned: misaligned by 20 um with 20 um of lead crowning on the pinion, near C;
- helical: the seed made helical (15 degrees) with three teeth on each gear (the 3D sector
  needs the neighbouring pairs the contact lines run onto), near C and B;
- helical-one-pair: the same with one tooth a gear, against the sections of that one
  tooth pair alone (what checks the coupling of engines/face_coupling.py on a helical
  tooth: benchmarks/face_coupling.py).
Per position: the load per unit length at each node plane, 3D and sections, their
difference (planes at least ``END_MM`` from the face ends, and the ends), the loaded
rotation's difference over the sections' elastic angle, the moment of the 3D contact
forces against the torque.

    python benchmarks/face_3d.py [--only ITEM ...] [--layers 14] [--out DIR]
    python benchmarks/face_3d.py --smoke --out DIR  # coarse, one position, 5 layers
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gearwear_ccx.ccx.solver import find_ccx  # noqa: E402
from gearwear_ccx.common.progress import Reporter  # noqa: E402
from gearwear_ccx.engines.condensed import CondensedEngine  # noqa: E402
from gearwear_ccx.engines.face import face_pass, face_points  # noqa: E402
from gearwear_ccx.engines.face_3d import solve_3d_position  # noqa: E402
from gearwear_ccx.engines.fields import Flanks, closing_angle  # noqa: E402
from gearwear_ccx.engines.helical import curve_grid, face_on_grid  # noqa: E402
from gearwear_ccx.engines.seam import PassSettings  # noqa: E402
from gearwear_ccx.inputs.case import FaceSpec, load_case  # noqa: E402
from gearwear_ccx.model.positions import pass_positions  # noqa: E402
from gearwear_ccx.wear.scene import build_scene  # noqa: E402

CASES = REPO / "cases"
END_MM = 3.0  # planes nearer the face ends than this are "the ends"
THREADS = os.cpu_count() or 1


def _seed(helix_deg: float = 0.0, misalignment_mm: float = 0.0, three_teeth: bool = False,
          coarse: bool = False, crowning_mm: float = 0.0):
    name = "seed_pom_steel_3_teeth.toml" if three_teeth else "seed_pom_steel_frictionless.toml"
    case = load_case(CASES / name)
    case = replace(case, pair=replace(case.pair, helix_angle_deg=helix_deg),
                   face=FaceSpec(misalignment_mm=misalignment_mm,
                                 pinion_crowning_mm=crowning_mm),
                   wear=replace(case.wear, friction_coefficient=0.0))
    if coarse:
        case = replace(case, mesh=replace(case.mesh, contact_size_mm=0.1, global_size_mm=1.5))
    return case


# item: (case, which positions (A-E letters), the 3D runs: hold_z flags)
ITEMS = {
    "aligned": (lambda coarse: _seed(coarse=coarse), "C", (True, False)),
    "misaligned": (lambda coarse: _seed(misalignment_mm=0.02, coarse=coarse), "BCD", (False,)),
    "crowned": (lambda coarse: _seed(misalignment_mm=0.02, crowning_mm=0.02, coarse=coarse),
                "C", (False,)),
    "helical": (lambda coarse: _seed(helix_deg=15.0, three_teeth=True, coarse=coarse), "CB",
                (False,)),
    # one tooth a gear, and the sections of that one pair alone: the check of the
    # coupling on a helical tooth (the three-tooth item's sections share a section's
    # load between teeth, which the coupling cannot split)
    "helical-one-pair": (lambda coarse: _seed(helix_deg=15.0, coarse=coarse), "CB",
                         (False,)),
}
ONE_PAIR_ALONE = {"helical-one-pair"}
SMOKE = {"misaligned": (ITEMS["misaligned"][0], "C", (False,))}


def _sections(scene, model, bodies, positions, at, coupling=None, alone=False):
    """The sections' solution at the positions ``at`` (indices into ``positions``);
    ``alone``: the one tooth pair's sections only (a helical one-pair model)."""
    if scene.geo.helix_angle_rad:
        grid = curve_grid(scene, bodies, Flanks.of(model), positions, Reporter(), "face")
        return face_on_grid(scene, bodies, grid, [positions[i] for i in at],
                            face_points(scene.case), coupling=coupling,
                            pairs=(0,) if alone else None)
    return face_pass(scene, model, bodies, [positions[i] for i in at], coupling=coupling)


def _compare(res, section, points, closing: float) -> dict:
    slice_load = np.interp(res.z_mm, points.z_mm, _section_load(section, points))
    diff = res.load_N_per_mm / slice_load - 1.0
    inner = np.abs(res.z_mm) <= 0.5 * (res.z_mm[-1] - res.z_mm[0]) - END_MM + 1e-9
    elastic = section.angle_rad - closing
    return {
        "g_mm": res.g_mm, "z_mm": res.z_mm.tolist(),
        "load_3d_N_per_mm": res.load_N_per_mm.tolist(),
        "load_sections_N_per_mm": slice_load.tolist(),
        "largest_difference_inside": float(np.max(np.abs(diff[inner]))),
        "difference_at_ends": [float(diff[0]), float(diff[-1])],
        "rotation_3d_rad": res.angle_rad, "rotation_sections_rad": section.angle_rad,
        "closing_rad": closing,
        "rotation_difference_of_elastic": float((res.angle_rad - section.angle_rad) / elastic),
        "moment_over_torque": float(res.moment_Nmm / res.torque_Nmm),
        "nodes": res.nodes, "elements": res.elements, "ccx_wall_s": res.ccx_wall_s,
    }


def _section_load(section, points) -> np.ndarray:
    """Per point across the face: the sections' load (a helical pair's summed over the
    pairs at that point, the load per unit face width a 3D plane carries)."""
    return np.bincount(section.contact_points(points), section.load_N_per_mm,
                       minlength=len(points.z_mm))


def run_item(name: str, spec, layers: int, out: Path, coarse: bool) -> dict:
    make, letters, holds = spec
    case = make(coarse)
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    ccx = find_ccx(None, os.environ)
    t0 = time.perf_counter()
    bodies = CondensedEngine(ccx, Reporter()).bodies(
        scene, model, out / name / "stiffness", PassSettings(threads=THREADS), "the mesh")
    positions = pass_positions(case, scene.geo, 0.0)
    loa = scene.geo.line_of_action.as_dict()
    g = np.array([p.g_mm for p in positions])
    at = [int(np.argmin(np.abs(g - loa[k]))) for k in letters]
    sections = _sections(scene, model, bodies, positions, at, alone=name in ONE_PAIR_ALONE)
    section_s = time.perf_counter() - t0
    points = face_points(case)
    flanks = Flanks.of(model)
    rows = []
    for i, section in zip(at, sections, strict=True):
        pos = positions[i]
        closing = closing_angle(scene, flanks, pos.roll_rad)
        for hold in holds:
            work = out / name / f"pos_{pos.index:03d}{'_held' if hold else ''}"
            res = solve_3d_position(scene, model, pos, layers, section.angle_rad, work, ccx,
                                    THREADS, hold_z=hold)
            row = {"position": pos.index, "hold_z": hold, **_compare(res, section, points,
                                                                     closing)}
            rows.append(row)
            print(f"{name} g = {pos.g_mm:.3f} mm{' (z held)' if hold else ''}: inside "
                  f"{100 * row['largest_difference_inside']:.2f} %, ends "
                  f"{100 * row['difference_at_ends'][0]:+.2f} / "
                  f"{100 * row['difference_at_ends'][1]:+.2f} %, rotation "
                  f"{100 * row['rotation_difference_of_elastic']:+.2f} % of the elastic "
                  f"angle, moment / torque {row['moment_over_torque']:.6f}, "
                  f"{res.elements} elements, {res.ccx_wall_s:.0f} s", flush=True)
    return {"name": name, "layers": layers, "contact_size_mm": case.mesh.contact_size_mm,
            "plane_elements": model.pinion.n_elements + model.gear.n_elements,
            "sections_wall_s": section_s, "positions": rows}


def render(records: dict, md: Path) -> None:
    lines = ["# The 3D check of the face's sections", "",
             "`python benchmarks/face_3d.py` (engines/face_3d.py against engines/face.py "
             "and helical.py; frictionless seed, the case's mesh stacked in "
             "`layers` C3D8/C3D6 layers across the 14 mm face).", "",
             "| item | g / mm | z held | 3D elements | load, largest difference "
             f">= {END_MM:g} mm from the ends | at the ends (z = -b/2 / +b/2) | rotation, "
             "3D - sections over the elastic angle | moment / torque | ccx wall / s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for rec in records.values():
        for r in rec["positions"]:
            lines.append(
                f"| {rec['name']} | {r['g_mm']:.3f} | {'yes' if r['hold_z'] else 'no'} | "
                f"{r['elements']:,} | {100 * r['largest_difference_inside']:.2f} % | "
                f"{100 * r['difference_at_ends'][0]:+.2f} % / "
                f"{100 * r['difference_at_ends'][1]:+.2f} % | "
                f"{100 * r['rotation_difference_of_elastic']:+.2f} % | "
                f"{r['moment_over_torque']:.5f} | {r['ccx_wall_s']:.0f} |")
    md.write_text("\n".join(lines) + "\n")


def plot(records: dict, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(records), figsize=(5 * len(records), 4.2), squeeze=False)
    for ax, rec in zip(axes[0], records.values(), strict=True):
        for j, r in enumerate(rec["positions"]):
            tag = f"g = {r['g_mm']:.2f} mm" + (", z held" if r["hold_z"] else "")
            ax.plot(r["z_mm"], r["load_3d_N_per_mm"], "o-", ms=3, color=f"C{j}",
                    label=f"3D, {tag}")
            ax.plot(r["z_mm"], r["load_sections_N_per_mm"], "--", color=f"C{j}",
                    label=f"sections, {tag}")
        ax.set_title(rec["name"], fontsize=10)
        ax.set_xlabel("z across the face / mm")
        ax.set_ylabel("load per unit face width / (N/mm)")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(ITEMS))
    ap.add_argument("--layers", type=int, default=14)
    ap.add_argument("--out", type=Path, default=Path("runs/face-3d"))
    ap.add_argument("--smoke", action="store_true",
                    help="coarse mesh, one position, 5 layers, everything into --out")
    args = ap.parse_args()
    items = SMOKE if args.smoke else {k: ITEMS[k] for k in (args.only or ITEMS)}
    layers = 5 if args.smoke else args.layers
    args.out.mkdir(parents=True, exist_ok=True)
    records = {k: run_item(k, v, layers, args.out, args.smoke) for k, v in items.items()}
    results = args.out if args.smoke else REPO / "benchmarks"
    figure = args.out if args.smoke else REPO / "docs"
    old = {} if args.smoke or not (results / "face_3d.json").exists() else json.loads(
        (results / "face_3d.json").read_text())
    records = {**old, **records}
    (results / "face_3d.json").write_text(json.dumps(records, indent=1))
    render(records, results / "face_3d.md")
    plot(records, figure / "face_3d_check.png")


if __name__ == "__main__":
    main()
