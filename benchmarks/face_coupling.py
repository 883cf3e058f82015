"""The coupled sections against the 3D check: `gearwear face`'s sections, uncoupled and
coupled by the teeth's 3D stiffness (engines/face_coupling.py), at the positions and on
the cases of benchmarks/face_3d.py, against the 3D contact solutions it stored
(benchmarks/face_3d.json: the same meshes, 14 layers). Per position: the load per unit
length, largest difference inside (at least 3 mm from the ends) and at the ends, and the
loaded rotation's difference over the sections' elastic angle, both ways.

    python benchmarks/face_coupling.py [--layers N] [--only ITEM ...] [--out DIR]
    python benchmarks/face_coupling.py --smoke --out DIR  # coarse, its own 3D check

(--layers: element layers per hat of the coupling, 2 by default.) "helical-one-pair"
checks the coupling on one helical tooth pair alone; "helical" (three teeth a gear) the
teeth's shares of each section's load as the coupling takes them (docs/face.md).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from face_3d import ITEMS, ONE_PAIR_ALONE, THREADS, _section_load, _sections  # noqa: E402

from gearwear_ccx.ccx.solver import find_ccx  # noqa: E402
from gearwear_ccx.common.progress import Reporter  # noqa: E402
from gearwear_ccx.engines.condensed import CondensedEngine  # noqa: E402
from gearwear_ccx.engines.face import face_points  # noqa: E402
from gearwear_ccx.engines.face_3d import solve_3d_position  # noqa: E402
from gearwear_ccx.engines.face_coupling import coupling_for  # noqa: E402
from gearwear_ccx.engines.fields import Flanks, closing_angle  # noqa: E402
from gearwear_ccx.engines.seam import PassSettings  # noqa: E402
from gearwear_ccx.model.positions import pass_positions  # noqa: E402
from gearwear_ccx.wear.scene import build_scene  # noqa: E402

END_MM = 3.0


def _against(stored: dict, section, points) -> dict:
    z = np.asarray(stored["z_mm"])
    load3d = np.asarray(stored["load_3d_N_per_mm"])
    load = np.interp(z, points.z_mm, _section_load(section, points))
    diff = load3d / load - 1.0  # as benchmarks/face_3d.py: 3D over sections
    inner = np.abs(z) <= 0.5 * (z[-1] - z[0]) - END_MM + 1e-9
    return {"load_N_per_mm": load.tolist(),
            "largest_difference_inside": float(np.max(np.abs(diff[inner]))),
            "difference_at_ends": [float(diff[0]), float(diff[-1])],
            # as benchmarks/face_3d.py: 3D less sections, over the sections' elastic angle
            "rotation_difference_of_elastic":
                float((stored["rotation_3d_rad"] - section.angle_rad)
                      / (section.angle_rad - stored["closing_rad"]))}


def _stored(name: str) -> dict:
    return json.loads((REPO / "benchmarks" / "face_3d.json").read_text())[name]


def _solved_3d(scene, model, bodies, positions, at: int, layers: int, work: Path, ccx
               ) -> dict:
    """The smoke's own 3D check at one position (benchmarks/face_3d.py's record)."""
    section = _sections(scene, model, bodies, positions, [at])[0]
    pos = positions[at]
    res = solve_3d_position(scene, model, pos, layers, section.angle_rad, work, ccx,
                            THREADS)
    return {"positions": [{
        "position": pos.index, "g_mm": pos.g_mm, "hold_z": False, "z_mm": res.z_mm.tolist(),
        "load_3d_N_per_mm": res.load_N_per_mm.tolist(), "rotation_3d_rad": res.angle_rad,
        "closing_rad": closing_angle(scene, Flanks.of(model), pos.roll_rad)}]}


def run_item(name: str, layers: int, out: Path, smoke: bool = False) -> dict:
    case = ITEMS[name][0](smoke)
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    ccx = find_ccx(None, os.environ)
    bodies = CondensedEngine(ccx, Reporter()).bodies(
        scene, model, out / name / "stiffness", PassSettings(threads=THREADS), "the mesh")
    positions = pass_positions(case, scene.geo, 0.0)
    span = (positions[0].g_mm, positions[-1].g_mm)
    stored = (_solved_3d(scene, model, bodies, positions, len(positions) // 2, 5,
                         out / name / "3d", ccx) if smoke else _stored(name))
    rows = [p for p in stored["positions"] if not p["hold_z"]]
    at = [int(p["position"]) for p in rows]
    points = face_points(case)
    t0 = time.perf_counter()
    coupling = coupling_for(case, span, out / name / "coupling", ccx, THREADS, layers)
    coupling_s = time.perf_counter() - t0
    alone = name in ONE_PAIR_ALONE
    plain = _sections(scene, model, bodies, positions, at, alone=alone)
    t1 = time.perf_counter()
    coupled = _sections(scene, model, bodies, positions, at, coupling, alone=alone)
    coupled_s = time.perf_counter() - t1
    result = []
    for row, a, b in zip(rows, plain, coupled, strict=True):
        entry = {"position": row["position"], "g_mm": row["g_mm"],
                 "z_mm": row["z_mm"], "load_3d_N_per_mm": row["load_3d_N_per_mm"],
                 "uncoupled": _against(row, a, points), "coupled": _against(row, b, points)}
        result.append(entry)
        for kind in ("uncoupled", "coupled"):
            e = entry[kind]
            print(f"{name} g = {row['g_mm']:.3f} mm {kind:>9}: inside "
                  f"{100 * e['largest_difference_inside']:5.2f} %, ends "
                  f"{100 * e['difference_at_ends'][0]:+6.2f} / "
                  f"{100 * e['difference_at_ends'][1]:+6.2f} %, rotation "
                  f"{100 * e['rotation_difference_of_elastic']:+6.2f} % of the elastic "
                  "angle", flush=True)
    return {"name": name, "layers_per_hat": layers, "coupling_s": coupling_s,
            "coupled_sections_s": coupled_s, "positions": result}


def render(records: dict) -> str:
    """The markdown table of a run (3D over sections, as benchmarks/face_3d.md)."""
    lines = ["| item | g / mm | sections | load, largest difference >= 3 mm from the ends "
             "| at the ends | rotation, 3D - sections over the elastic angle |",
             "|---|---|---|---|---|---|"]
    for rec in records.values():
        for row in rec["positions"]:
            for kind in ("uncoupled", "coupled"):
                e = row[kind]
                lines.append(
                    f"| {rec['name']} | {row['g_mm']:.3f} | {kind} | "
                    f"{100 * e['largest_difference_inside']:.2f} % | "
                    f"{100 * e['difference_at_ends'][0]:+.1f} / "
                    f"{100 * e['difference_at_ends'][1]:+.1f} % | "
                    f"{100 * e['rotation_difference_of_elastic']:+.2f} % |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=2, help="element layers per hat")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--out", type=Path, default=Path("face_coupling_runs"))
    ap.add_argument("--smoke", action="store_true",
                    help="coarse misaligned seed, one position, its own 3D check (5 layers)")
    args = ap.parse_args(argv)
    if args.smoke:
        out = {"misaligned": run_item("misaligned", 1, args.out, smoke=True)}
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "face_coupling.json").write_text(json.dumps(out, indent=1))
        (args.out / "face_coupling.md").write_text(render(out))
        return 0
    names = args.only or ["aligned", "misaligned", "crowned", "helical-one-pair", "helical"]
    out = {name: run_item(name, args.layers, args.out) for name in names}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "face_coupling.json").write_text(json.dumps(out, indent=1))
    (args.out / "face_coupling.md").write_text(render(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
