"""`gearwear face`: the unworn pair's load across the face width under misalignment and
crowning, its face load factor K_Hbeta along the path, against ISO 6336-1.

One pass of the case's positions on the condensed flanks (engines/face.py): face.csv
(per position and point across the face: the gap, the load per unit length, the largest
pressure), face.json (per position K_Hbeta, the ISO formula with the model's own secant
mesh stiffness; the pass's largest), face.png. ISO 6336-1's K_Hbeta is given for the
misalignment alone (F_betay = f_ma: no running-in allowance, a polymer gear's wear is
what this tool follows instead; crowning's allowance is not ISO's formula here), with
c_gammabeta = 0.85 c_gammaalpha of ISO's method B and F_m/b = F_t/b at the reference
circle.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..ccx.solver import CcxInfo
from ..common.progress import Reporter
from ..engines.condensed import CondensedBodies, CondensedEngine
from ..engines.face import (
    FacePoints,
    FacePosition,
    face_pass,
    face_points,
    face_table,
    secant_stiffness,
)
from ..engines.face_coupling import FaceCoupling, coupling_case, coupling_for
from ..engines.fields import Flanks
from ..engines.helical import (
    CurveGrid,
    contact_line_length_mm,
    curve_grid,
    face_on_grid,
    one_pair_model,
)
from ..engines.seam import PassSettings
from ..gear.geometry import tooth_loss_degree
from ..inputs.case import Case, FaceSpec
from ..model.positions import Position, pass_positions
from ..run.wear_loop import RunOptions
from ..standards.iso6336 import FACE_STIFFNESS_RATIO, face_load_factor, iso_stiffness
from ..standards.vdi2736 import flank_length_mm, mean_wear_mm
from ..views.flank_surface import flank_points, write_flank_surface
from ..views.plots import plot_face, plot_face_life, plot_flank_maps
from ..wear.scene import Scene, build_scene, flank_g
from .face_life import check_run_in, face_run_in, run_in_summary
from .helical_life import helical_run_in, transverse_life_case
from .life import plan_life, run_life, wear_limit


@dataclass(frozen=True)
class FaceSummary:
    """What face.json holds: the pass's K_Hbeta and ISO 6336-1's beside it."""

    points: int
    face_width_mm: float
    misalignment_um: float
    crowning_um: float  # both gears' together
    g_mm: list[float]
    face_load_factor: list[float]  # per position
    formula_with_model_stiffness: list[float]  # ISO's formula, the model's c and load
    model_stiffness_N_per_mm_um: list[float]  # per position, secant at the mean load
    largest: float
    largest_at_g_mm: float
    iso_face_load_factor: float | None  # the misalignment alone (None with crowning)
    iso_stiffness_N_per_mm_um: float  # c_gammabeta
    iso_load_N_per_mm: float  # F_t / b
    wall_s: float
    run_in: dict | None = None  # with --run-in: studies/face_life.run_in_summary
    helix: dict | None = None  # a helical pair: its helix and contact lines (_helix_block)
    coupling: dict | None = None  # how the sections are coupled (_coupling)


def _formula(result: FacePosition, case: Case, base_radius_mm: float) -> tuple[float, float]:
    """(ISO's formula with the model's secant stiffness and normal load per mm, that
    stiffness) at one position; NaN with crowning (the formula is the misalignment's) or
    a helix (the load varies along the contact lines)."""
    c = secant_stiffness(result, case, base_radius_mm)
    if (case.face.pinion_crowning_mm + case.face.gear_crowning_mm > 0.0
            or case.pair.helix_angle_deg != 0.0):
        return math.nan, c
    load = result.torque_Nmm / case.face_width_mm / base_radius_mm
    return face_load_factor(1e3 * case.face.misalignment_mm, c, load), c


def summarise(case: Case, geo, results: list[FacePosition], points: FacePoints,
              wall_s: float, aligned: list[FacePosition] | None = None) -> FaceSummary:
    rb = geo.pinion.base_radius_mm
    factors = [r.face_load_factor(points) for r in results]
    formula = [_formula(r, case, rb) for r in results]
    k = int(np.argmax(factors))
    crowning = case.face.pinion_crowning_mm + case.face.gear_crowning_mm
    c_iso = FACE_STIFFNESS_RATIO * iso_stiffness(case, geo).mesh
    load_iso = case.torque_Nmm / geo.pinion.reference_radius_mm / case.face_width_mm
    iso = (None if crowning > 0.0 else
           face_load_factor(1e3 * case.face.misalignment_mm, c_iso, load_iso))
    return FaceSummary(
        len(points.z_mm), case.face_width_mm, 1e3 * case.face.misalignment_mm,
        1e3 * crowning, [r.g_mm for r in results], factors, [f for f, _ in formula],
        [c for _, c in formula], factors[k], results[k].g_mm, iso, c_iso, load_iso, wall_s,
        helix=(_helix_block(case, geo, results, points, aligned) if geo.helix_angle_rad
               else None))


def _helix_block(case: Case, geo, results: list[FacePosition], points: FacePoints,
                 aligned: list[FacePosition] | None) -> dict:
    """face.json's helix block: the helix, the overlap ratio, per position the contact
    lines' length (all, and those carrying load) and their mean over one base pitch
    around the pitch point against ISO 6336's b eps_alpha / cos(beta_b); with
    misalignment or crowning, per position the largest load per unit length over the
    aligned face's (the deviations' own factor, ISO's K_Hbeta's counterpart: an aligned
    helical pair's load already varies along its contact lines)."""
    deviation = (None if aligned is None else
                 [float(r.load_N_per_mm.max() / a.load_N_per_mm.max())
                  for r, a in zip(results, aligned, strict=True)])
    one_pair = one_pair_model(case)
    # with neighbouring teeth a section's curve holds all its pairs: no lines resolved
    loaded, geometric, mean = _contact_lines(geo, results, points) if one_pair else (
        None, None, None)
    cos_bb = math.cos(geo.base_helix_angle_rad)
    return {
        "helix_angle_deg": math.degrees(geo.helix_angle_rad),
        "base_helix_angle_deg": math.degrees(geo.base_helix_angle_rad),
        "normal_module_mm": geo.normal_module_mm,
        "transverse_module_mm": geo.pinion.module_mm,
        "transverse_pressure_angle_deg": math.degrees(geo.pinion.pressure_angle_rad),
        "transverse_contact_ratio": geo.contact_ratio,
        "overlap_ratio": geo.overlap_ratio(case.face_width_mm),
        "contact_line_length_mm": loaded,
        "geometric_contact_line_length_mm": geometric,
        "mean_contact_line_length_mm": mean,
        "iso_mean_contact_line_length_mm": case.face_width_mm * geo.contact_ratio / cos_bb,
        "one_pair_model": one_pair,
        "deviation_factor": deviation,
        "largest_deviation_factor": None if deviation is None else max(deviation),
        **_vdi_block(case, geo),
    }


def _contact_lines(geo, results: list[FacePosition], points: FacePoints
                   ) -> tuple[list[float], list[float], float | None]:
    """Per position the length of the contact lines carrying load and of all of them,
    and the loaded ones' mean over one base pitch around C (None where the pass does not
    cover it)."""
    g = np.array([r.g_mm for r in results])
    loaded = np.array([contact_line_length_mm(r, points, geo, True) for r in results])
    geometric = [contact_line_length_mm(r, points, geo, False) for r in results]
    pb, centre = geo.pinion.base_pitch_mm, geo.line_of_action.g_C_mm
    window = np.linspace(centre - 0.5 * pb, centre + 0.5 * pb, 401)
    inside = (window >= g[0]) & (window <= g[-1])
    mean = float(np.mean(np.interp(window, g, loaded))) if inside.all() else None
    return loaded.tolist(), geometric, mean


def _vdi_block(case: Case, geo) -> dict:
    """VDI 2736-2's mean wear of the pinion per load cycle for the helical pair (H_V with
    the helix, the transverse flank length) and its life to 0.1 normal module; None with
    a wear law other than a constant k_w."""
    if not case.wear.law.is_constant:
        return {"vdi_mean_wear_mm_per_cycle": None, "vdi_life_cycles": None}
    hv = tooth_loss_degree(geo)
    rate = mean_wear_mm(case.torque_Nmm, 1.0, hv,
                        case.pinion_material.wear_coefficient_mm3_per_Nmm,
                        case.face_width_mm, geo.pinion.teeth, flank_length_mm(geo))
    limit = wear_limit(case, None, None)  # 0.1 of the case's (normal) module
    return {"vdi_tooth_loss_degree": hv, "vdi_mean_wear_mm_per_cycle": rate,
            "vdi_wear_limit_mm": limit, "vdi_life_cycles": limit / rate}


def pressure_map(results: list[FacePosition], points: FacePoints,
                 g_mm: np.ndarray) -> np.ndarray:
    """(len(g_mm), points) the largest contact pressure over the pass at each flank
    point: each contact's at the grid g nearest its own g on the path."""
    out = np.zeros((len(g_mm), len(points.z_mm)))
    for r in results:
        row = np.argmin(np.abs(r.contact_g()[:, None] - g_mm[None, :]), axis=1)
        np.maximum.at(out, (row, r.contact_points(points)), r.p_max_MPa)
    return out


def _maps(out_dir: Path, case: Case, results, points: FacePoints, positions,
          summary: FaceSummary) -> None:
    """face_maps.png: the unworn largest pressure over the flank; with --run-in also
    each section's wear at the end of the even face's life."""
    g = np.array([p.g_mm for p in positions])
    maps = [("largest contact pressure, unworn", "MPa", pressure_map(results, points, g))]
    run_in = summary.run_in
    if run_in is not None and run_in.get("wear_map_end_mm") is not None:
        maps.append(("wear at the end of the run-in", "mm",
                     np.asarray(run_in["wear_map_end_mm"])))
    plot_flank_maps(out_dir, g, points.z_mm, maps, f"{case.name}: over the pinion flank")


def _helical_results(scene, model, bodies, positions, points: FacePoints,
                     report: Reporter, coupling: FaceCoupling | None
                     ) -> tuple[list[FacePosition], list | None, CurveGrid]:
    """A helical pair's face on the pass's curves, (with misalignment or crowning) the
    aligned face on the same curves, whose largest load the deviations' factor is taken
    against, and the curves."""
    grid = curve_grid(scene, bodies, Flanks.of(model), positions, report, "face")
    results = face_on_grid(scene, bodies, grid, positions, points, coupling=coupling)
    if scene.case.face.even:
        return results, None, grid
    aligned = replace(points, gap_mm=np.zeros_like(points.gap_mm))
    return (results, face_on_grid(scene, bodies, grid, positions, aligned,
                                  coupling=coupling), grid)


def _coupling(case: Case, positions, work: Path, ccx: CcxInfo, threads: int
              ) -> tuple[FaceCoupling | None, dict]:
    """The sections' coupling by the teeth's 3D stiffness where the case asks for it and
    the model can take it, and face.json's record of it."""
    if case.mesh.face_coupling == "none":
        return None, {"kind": "none", "why": "[mesh] face_coupling = \"none\""}
    coupling = coupling_for(case, (positions[0].g_mm, positions[-1].g_mm), work, ccx,
                            threads)
    body = coupling.bodies[0]
    return coupling, {
        "kind": "3d", "bodies": [b.role for b in coupling.bodies],
        "teeth_shared": not one_pair_model(case),
        "hats_across_face": len(body.z_mm), "layers": coupling.layers,
        "profile_points": len(body.radius_mm),
        "flank_element_mm": coupling_case(case).mesh.contact_size_mm,
        "wall_s": coupling.wall_s}


@dataclass(frozen=True)
class _FacePass:
    """The solved pass the run-in continues from."""

    scene: Scene
    bodies: CondensedBodies
    positions: list[Position]
    points: FacePoints
    results: list[FacePosition]
    coupling: FaceCoupling | None
    grid: CurveGrid | None  # a helical pair's torque curves


def run_face(case: Case, out_dir: Path, ccx: CcxInfo, report: Reporter | None = None,
             run_in: RunOptions | None = None) -> FaceSummary:
    """The face analysis of ``case`` into ``out_dir`` (face.csv, face.json, face.png,
    face_maps.png, face_flank.vtu); with ``run_in`` (the life's options) also the run-in
    over the even face's life to 0.1 module in ``out_dir/life`` (face_life.csv,
    face_life/face_NNN.csv, face_life.png, face.json's run_in)."""
    t0 = time.perf_counter()
    report = report or Reporter()
    if run_in is not None:
        check_run_in(case)
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    settings = PassSettings(threads=os.cpu_count() or 1)
    bodies = CondensedEngine(ccx, report).bodies(scene, model, out_dir / "work", settings,
                                                 "the unworn mesh")
    points = face_points(case)
    positions = pass_positions(case, scene.geo, 0.0)
    coupling, coupling_record = _coupling(case, positions, out_dir / "work" / "coupling",
                                          ccx, settings.threads)
    aligned, grid = None, None
    if scene.geo.helix_angle_rad:
        results, aligned, grid = _helical_results(scene, model, bodies, positions, points,
                                                  report, coupling)
    else:
        results = face_pass(scene, model, bodies, positions, report, coupling=coupling)
    report.run_finished()
    face_table(results, points).to_csv(out_dir / "face.csv", index=False,
                                       float_format="%.9g")
    summary = replace(summarise(case, scene.geo, results, points, time.perf_counter() - t0,
                                aligned), coupling=coupling_record)
    solved = _FacePass(scene, bodies, positions, points, results, coupling, grid)
    if run_in is not None:
        summary = replace(summary, run_in=_run_in(case, solved, out_dir, ccx, report,
                                                  run_in))
    (out_dir / "face.json").write_text(json.dumps(asdict(summary), indent=2))
    _flank_vtu(out_dir, model, solved, summary)
    plot_face(out_dir, scene.geo, summary, f"{case.name}: load across the face")
    _maps(out_dir, case, results, points, positions, summary)
    return summary


def _run_in(case: Case, solved: _FacePass, out_dir: Path, ccx: CcxInfo, report: Reporter,
            opts: RunOptions) -> dict:
    """The even face's life to 0.1 (normal) module, to the wear limit, whatever fails
    first (a helical pair's: its transverse section's, studies/helical_life.py), and the
    sections' run-in over it."""
    even = transverse_life_case(case) if solved.grid is not None else replace(
        case, face=FaceSpec())
    limit = wear_limit(case, None, None)
    plan = plan_life(even, opts, limit, None, "wear")
    run_life(plan, out_dir / "life", ccx, report)
    if solved.grid is None:
        run_in = face_run_in(solved.results, solved.points, out_dir / "life",
                             solved.scene.geo.pinion.base_radius_mm)
    else:
        run_in = helical_run_in(solved.scene, solved.bodies, solved.grid, solved.positions,
                                solved.results, solved.points, solved.coupling,
                                out_dir / "life")
    run_in.table().to_csv(out_dir / "face_life.csv", index=False, float_format="%.9g")
    _update_tables(out_dir / "face_life", run_in, solved)
    plot_face_life(out_dir, run_in, limit, f"{case.name}: run-in across the face")
    spur = solved.grid is None
    reference = ("the even face" if spur else
                 f"the transverse section (a spur pair of m_t = {even.pair.module_mm:.5g} mm)")
    factor = "K_Hbeta" if spur else "the contact lines' largest load over their mean"
    return {**run_in_summary(run_in, limit), "reference_life": reference,
            "factor": factor, "wear_map_end_mm": run_in.wear_map_end_mm.tolist()}


def _update_tables(folder: Path, run_in, solved: _FacePass) -> None:
    """DIR/face_life/face_NNN.csv: per update of the life, each section's load over the
    mean at every position and its wear (FaceRunIn.update_table)."""
    folder.mkdir(exist_ok=True)
    g = np.array([p.g_mm for p in solved.positions])
    for k in range(len(run_in.cycles)):
        run_in.update_table(k, g, solved.points.z_mm).to_csv(
            folder / f"face_{k + 1:03d}.csv", index=False, float_format="%.9g")


def _flank_vtu(out_dir: Path, model, solved: _FacePass, summary: FaceSummary) -> None:
    """face_flank.vtu: the pinion flank across the face, with the unworn largest
    pressure and, after a run-in, the wear at its end."""
    geo = solved.scene.geo
    xy, _ = Flanks.of(model).pinion[model.reference_chain]
    g = np.array([p.g_mm for p in solved.positions])
    turn = math.tan(geo.helix_angle_rad) / geo.pinion.reference_radius_mm
    pts = flank_points(xy, flank_g(geo, xy), g, solved.points.z_mm, turn)
    fields = {"p_max_unworn_MPa": pressure_map(solved.results, solved.points, g)}
    if summary.run_in is not None:
        fields["wear_end_mm"] = np.asarray(summary.run_in["wear_map_end_mm"])
    write_flank_surface(out_dir / "face_flank.vtu", pts, len(g), len(solved.points.z_mm),
                        fields)


def face_lines(summary: FaceSummary) -> list[str]:
    """What `gearwear face` prints."""
    iso = ("not given (crowning: ISO's formula is the misalignment's)"
           if summary.iso_face_load_factor is None else
           f"{summary.iso_face_load_factor:.3f} (F_betay = f_ma {summary.misalignment_um:g}"
           f" um, c_gammabeta {summary.iso_stiffness_N_per_mm_um:.2f} N/(mm um), F_t/b "
           f"{summary.iso_load_N_per_mm:.1f} N/mm)")
    k = int(np.argmax(summary.face_load_factor))
    formula = summary.formula_with_model_stiffness[k]
    lines = [
        f"face {summary.face_width_mm:g} mm, {summary.points} points; misalignment "
        f"{summary.misalignment_um:g} um, crowning {summary.crowning_um:g} um (both gears)",
        ("largest load per unit length over the mean along the contact lines (not ISO's "
         "K_Hbeta for a helical pair: see the deviations' factor) " if summary.helix else
         "K_Hbeta (largest load per unit length over the mean) ")
        + f"{summary.largest:.3f} at "
        f"g = {summary.largest_at_g_mm:.3f} mm; along the path "
        f"{min(summary.face_load_factor):.3f}-{summary.largest:.3f}",
        f"ISO 6336-1 K_Hbeta: {iso}",
    ]
    if not math.isnan(formula):
        lines.append(f"ISO's formula with the model's own mesh stiffness there "
                     f"({summary.model_stiffness_N_per_mm_um[k]:.2f} N/(mm um)): "
                     f"{formula:.3f}")
    if summary.helix:
        lines += _helix_lines(summary.helix)
    lines.append(_coupling_line(summary.coupling))
    return lines + (_run_in_lines(summary.run_in) if summary.run_in else [])


def _coupling_line(record: dict | None) -> str:
    if record is None or record["kind"] == "none":
        why = "" if record is None else f" ({record['why']})"
        return ("(sections across the face coupled only by the common rotation, as ISO "
                f"6336-1's model: no shear between them{why}; the unworn pair)")
    return (f"(sections across the face coupled by the {' and '.join(record['bodies'])}'s "
            f"3D stiffness: a ccx export of {record['layers']} layers, "
            f"{record['hats_across_face']} x {record['profile_points']} loads on the flank, "
            f"{record['wall_s']:.1f} s; the unworn pair)")


def _helix_lines(block: dict) -> list[str]:
    """A helical pair's lines: its helix and the contact lines' length."""
    mean = block["mean_contact_line_length_mm"]
    iso = block["iso_mean_contact_line_length_mm"]
    pairs = ("the one tooth pair's curves summed over the pairs touching" if
             block["one_pair_model"] else "the model's neighbouring teeth share the load")
    deviation = ([] if block["deviation_factor"] is None else [
        "the deviations' own factor (largest load per unit length over the aligned "
        f"face's, against ISO's K_Hbeta): {min(block['deviation_factor']):.3f}-"
        f"{block['largest_deviation_factor']:.3f} along the path"])
    vdi = ([] if block["vdi_life_cycles"] is None else [
        f"VDI 2736-2 (H_V {block['vdi_tooth_loss_degree']:.5f} with the helix): mean wear "
        f"{block['vdi_mean_wear_mm_per_cycle']:.4g} mm per load cycle, life to "
        f"{block['vdi_wear_limit_mm']:g} mm {block['vdi_life_cycles']:,.0f} load cycles"])
    return deviation + vdi + [
        f"helix {block['helix_angle_deg']:g} deg (base {block['base_helix_angle_deg']:.3f}"
        f" deg), transverse module {block['transverse_module_mm']:.4f} mm, alpha_t "
        f"{block['transverse_pressure_angle_deg']:.4f} deg; eps_alpha "
        f"{block['transverse_contact_ratio']:.3f}, eps_beta {block['overlap_ratio']:.3f} "
        f"({pairs})",
        _lines_line(block, mean, iso),
    ]


def _lines_line(block: dict, mean: float | None, iso: float) -> str:
    lengths = block["contact_line_length_mm"]
    if lengths is None:
        return ("contact lines: not resolved with neighbouring teeth in the model (a "
                "section's load is all its pairs' load per unit face width)")
    return ("contact lines carrying load: " f"{min(lengths):.2f}-{max(lengths):.2f} mm "
            "along the path; " + ("their mean over a base pitch not covered by the pass"
                                  if mean is None else
                                  f"mean over a base pitch {mean:.3f} mm, ISO 6336's "
                                  f"b eps_alpha / cos(beta_b) {iso:.3f} mm "
                                  f"({100.0 * (mean / iso - 1.0):+.2f} %)"))


def _run_in_lines(block: dict) -> list[str]:
    """The run-in's lines: how K_Hbeta fell, when it evened, the lives beside the mean
    load's."""
    def cycles(v):
        return "not reached" if v is None else f"{v:,.0f}"

    evened = block["evened_at_cycles"]
    return [
        f"run-in over {block['reference_life']}'s life to {block['wear_limit_mm']:g} mm: "
        f"{block['factor']} "
        f"{block['face_load_factor_first']:.3f} -> {block['face_load_factor_last']:.3f} "
        f"(largest over the pass), {block['face_load_factor_mean_first']:.3f} -> "
        f"{block['face_load_factor_mean_last']:.3f} (its mean over the positions), "
        + ("never within a tenth of its excess" if evened is None else
           f"within a tenth of its unworn excess after {evened:,.0f} load cycles"),
        f"  the most worn section over the mean load at the end: largest wear x "
        f"{block['wear_ratio_max_end']:.3f}, mean along the path x "
        f"{block['wear_ratio_mean_end']:.3f}",
        f"  life by the largest wear on the path: mean load "
        f"{cycles(block['life_cycles_max_mean_load'])}, the face's most worn section "
        f"{cycles(block['life_cycles_max_face'])} load cycles",
        f"  life by the mean wear along the path: mean load "
        f"{cycles(block['life_cycles_mean_mean_load'])}, the most worn section "
        f"{cycles(block['life_cycles_mean_worst_section'])} load cycles",
    ]


__all__ = ["FaceSummary", "face_lines", "run_face", "summarise"]
