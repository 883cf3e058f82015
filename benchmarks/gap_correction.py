"""Does the run-in's gap correction hold? The face's run-in (studies/face_life.py,
helical_life.py) keeps the unworn mesh's torque curves and lets the wear act as a gap;
this check solves the worn mesh itself at the end of the even face's life and sets it
against the unworn curve moved by the gap the wear opened.

The seed's even life to 0.1 module (`gearwear life`, dN auto) is run into --out/life (or
an existing life folder is read with --life); its last state's worn pinion (and a
wearing gear) is condensed like the unworn one (engines/condensed.py), and at positions
along the path both transverse models are solved at the position's mean torque per mm.
Per position: the gap the wear opened (the rigid closing angle's change times r_b1), the
elastic angle worn over unworn (the stiffness change the correction leaves out), and the
correction's error: the unworn curve's torque at the worn model's rotation less the gap,
over the mean torque (0 if the correction were exact).

    python benchmarks/gap_correction.py [--life DIR | --limit-mm MM] [--out DIR]
    python benchmarks/gap_correction.py --smoke --out DIR  # coarse seed, 0.02 mm of wear
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gearwear_ccx.ccx.solver import find_ccx  # noqa: E402
from gearwear_ccx.common.progress import Reporter  # noqa: E402
from gearwear_ccx.engines.condensed import CondensedEngine  # noqa: E402
from gearwear_ccx.engines.face import torque_curve  # noqa: E402
from gearwear_ccx.engines.fields import Flanks  # noqa: E402
from gearwear_ccx.engines.seam import PassSettings  # noqa: E402
from gearwear_ccx.inputs.case import load_case  # noqa: E402
from gearwear_ccx.model.positions import (  # noqa: E402
    initial_angle_guess,
    pass_positions,
    torque_per_width,
)
from gearwear_ccx.run.run_folder import STATE, RunState, read_state_file  # noqa: E402
from gearwear_ccx.run.wear_loop import RunOptions  # noqa: E402
from gearwear_ccx.studies.life import plan_life, run_life, wear_limit  # noqa: E402
from gearwear_ccx.wear.scene import build_scene  # noqa: E402

THREADS = os.cpu_count() or 1
EVERY = 3  # every third position of the pass


def _case(smoke: bool):
    case = load_case(REPO / "cases" / "seed_pom_steel.toml")
    if smoke:
        case = replace(case, mesh=replace(case.mesh, contact_size_mm=0.1,
                                          global_size_mm=1.5))
    return case


def _life(case, out: Path, smoke: bool, limit_mm: float | None) -> Path:
    limit = 0.02 if smoke else limit_mm or wear_limit(case, None, None)
    plan = plan_life(case, RunOptions(None, jobs=THREADS), limit, None, "wear")
    run_life(plan, out / "life", find_ccx(None, os.environ), Reporter())
    return out / "life"


def _curves(scene, pair, positions, work: Path, label: str):
    model = pair.model(scene)
    bodies = CondensedEngine(find_ccx(None, os.environ), Reporter()).bodies(
        scene, model, work, PassSettings(threads=THREADS), label)
    flanks = Flanks.of(model)
    elastic = initial_angle_guess(scene.case, scene.geo)
    return [torque_curve(scene, bodies, flanks, p,
                         torque_per_width(scene.case, scene.geo, p.g_mm), elastic, label)
            for p in positions]


def check(case, life_dir: Path, out: Path) -> dict:
    saved, problem = read_state_file(life_dir / STATE)
    if saved is None:
        raise SystemExit(f"{life_dir / STATE}: {problem}")
    state = RunState.from_arrays(saved)
    scene, unworn_pair, _ = build_scene(case)
    positions = pass_positions(case, scene.geo, 0.0)[::EVERY]
    unworn = _curves(scene, unworn_pair, positions, out / "unworn", "unworn")
    worn = _curves(scene, state.pair, positions, out / "worn", "worn")
    rb = scene.geo.pinion.base_radius_mm
    rows = []
    for p, u, w in zip(positions, unworn, worn, strict=True):
        mean = torque_per_width(case, scene.geo, p.g_mm)
        at_worn = float(np.interp(mean, w.torque_Nmm_per_mm, w.angle_rad))
        at_unworn = float(np.interp(mean, u.torque_Nmm_per_mm, u.angle_rad))
        shift = float(w.angle_rad[0] - u.angle_rad[0])
        corrected = float(u.torque_at(np.array([at_worn - shift]))[0])
        slope = (float(w.slope_at(np.array([at_worn]))[0])
                 / float(u.slope_at(np.array([at_unworn]))[0]))
        rows.append({
            "g_mm": p.g_mm, "gap_um": 1e3 * rb * shift,
            "elastic_worn_over_unworn": (at_worn - w.angle_rad[0])
            / (at_unworn - u.angle_rad[0]),
            "tangent_stiffness_worn_over_unworn": slope,
            "correction_error": corrected / mean - 1.0})
        print(f"g = {p.g_mm:7.3f} mm: gap {rows[-1]['gap_um']:8.2f} um, elastic angle "
              f"worn / unworn {rows[-1]['elastic_worn_over_unworn']:.4f}, tangent "
              f"stiffness {slope:.4f}, the correction's torque error "
              f"{100 * rows[-1]['correction_error']:+.2f} %", flush=True)
    loaded = [r for r in rows if abs(r["gap_um"]) > 0.0]
    return {"life": str(life_dir), "cycles": state.done,
            "largest_gap_um": max(abs(r["gap_um"]) for r in rows),
            "largest_correction_error": max(abs(r["correction_error"]) for r in loaded),
            "tangent_stiffness_range": [min(r["tangent_stiffness_worn_over_unworn"]
                                            for r in rows),
                                        max(r["tangent_stiffness_worn_over_unworn"]
                                            for r in rows)],
            "positions": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--life", type=Path, default=None, help="a finished life folder")
    ap.add_argument("--out", type=Path, default=Path("gap_correction_runs"))
    ap.add_argument("--limit-mm", type=float, default=None,
                    help="the life's wear limit (default 0.1 module)")
    ap.add_argument("--smoke", action="store_true")
    args = ap.parse_args(argv)
    case = _case(args.smoke)
    args.out.mkdir(parents=True, exist_ok=True)
    life = args.life or _life(case, args.out, args.smoke, args.limit_mm)
    record = check(case, life, args.out)
    (args.out / "gap_correction.json").write_text(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
