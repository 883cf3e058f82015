"""A life with its numerical error: three meshes and a halved step, Roache's grid
convergence index (GCI) of the case's mesh, and the step's share of the error.

Three lives on systematically refined meshes (the case's, and its element sizes times r
and r^2, r = 1.3; the refinement bands as they are) give, for each life criterion, the
observed order p (Celik et al. 2008, J. Fluids Eng. 130 078001, eqs. 3-4: a fixed point
for unequal ratios), Richardson's extrapolated life and the GCI of the case's mesh,
GCI = F_s e_a / (r^p - 1) with e_a the relative change from the next coarser mesh. F_s is
1.25 where the three are in the asymptotic range, taken here as an observed order within
0.5-3 (the formal order of a linear contact surface is 1-2), and 3 otherwise (Roache's
factor for a study that does not show its order). Where the three are not monotone
(R = e21/e32 outside 0..1) the study says "oscillatory" (R < 0) or "divergent" (R >= 1)
and gives no extrapolation and no GCI; the spread of the three lives over the case mesh's
is then the error bar it gives. A fourth life on the case's mesh with the tolerance of dN auto
halved (dN halved when fixed) gives the step's error, |L(tol/2) - L| / L, and its share
of the two.

The four lives run as Dask tasks like a sweep's points (a LocalCluster of 2 workers here,
or --scheduler), the case's life in the life folder itself and the other three under
``convergence/``; the result is life.json's ``convergence`` block.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from ..common.errors import GearwearError, InputError, one_line
from ..run.cluster import dask_client
from ..run.run_folder import atomic_write
from ..run.wear_loop import RunOptions

REFINEMENT_RATIO = 1.3  # element sizes of the two coarser meshes: x r, x r^2
SAFETY_ASYMPTOTIC = 1.25
SAFETY_OTHERWISE = 3.0
ASYMPTOTIC_ORDERS = (0.5, 3.0)  # observed orders taken as the asymptotic range
SCALED_MESH_KEYS = ("contact_size_mm", "global_size_mm")  # the element sizes
ORDER_ITERATIONS = 100
FOLDER = "convergence"


@dataclass(frozen=True)
class GridConvergence:
    """One quantity on three meshes, fine to coarse, and what they say of it."""

    h: tuple[float, float, float]  # representative element sizes (the contact size), mm
    values: tuple[float, float, float]
    kind: str  # "monotone", "oscillatory", "divergent", "unchanged" or "not reached"
    order: float | None  # observed order p
    extrapolated: float | None  # Richardson's value from the two finer meshes
    relative_change: float | None  # e_a21 = |(phi1 - phi2) / phi1|
    extrapolated_error: float | None  # e_ext21 = |(phi_ext - phi1) / phi_ext|
    gci: float | None  # GCI of the fine (the case's) mesh, relative
    safety_factor: float | None
    asymptotic: bool
    # (largest - smallest) / the case mesh's value: the error bar of three lives that are
    # not monotone (Roache's oscillation range), None where one was not reached
    spread: float | None = None


def observed_order(r21: float, r32: float, e21: float, e32: float) -> float:
    """The observed order p of three values with changes e21 = phi2 - phi1 and e32 =
    phi3 - phi2 on ratios r21, r32: p = |ln|e32/e21| + q(p)| / ln r21 with q(p) =
    ln((r21^p - s)/(r32^p - s)), s = sign(e32/e21) (Celik eqs. 3a-c), by fixed-point
    iteration from q = 0; q = 0 and no iteration for equal ratios."""
    s = math.copysign(1.0, e32 / e21)
    ratio = abs(e32 / e21)
    p = abs(math.log(ratio)) / math.log(r21)
    for _ in range(ORDER_ITERATIONS):
        q = math.log((r21 ** p - s) / (r32 ** p - s))
        new = abs(math.log(ratio) + q) / math.log(r21)
        if abs(new - p) < 1e-12:
            return new
        p = new
    return p


def grid_convergence(h: tuple[float, float, float], values: tuple[Any, Any, Any]
                     ) -> GridConvergence:
    """The GCI study of three values on meshes of sizes ``h`` (fine to coarse)."""
    if any(v is None or not math.isfinite(v) for v in values):
        return GridConvergence(h, values, "not reached", None, None, None, None, None, None,
                               False)
    f1, f2, f3 = (float(v) for v in values)
    spread = (max(f1, f2, f3) - min(f1, f2, f3)) / abs(f1) if f1 else math.inf
    e21, e32 = f2 - f1, f3 - f2
    rel = abs(e21 / f1) if f1 else math.inf
    if e21 == 0.0:
        return GridConvergence(h, values, "unchanged", None, f1, 0.0, 0.0, 0.0,
                               SAFETY_ASYMPTOTIC, True, spread)
    ratio = e21 / e32 if e32 else math.inf
    if not 0.0 < ratio < 1.0:
        kind = "oscillatory" if ratio < 0.0 else "divergent"
        return GridConvergence(h, values, kind, None, None, rel, None, None, None, False,
                               spread)
    r21, r32 = h[1] / h[0], h[2] / h[1]
    p = observed_order(r21, r32, e21, e32)
    grow = r21 ** p
    extrapolated = (grow * f1 - f2) / (grow - 1.0)
    asymptotic = ASYMPTOTIC_ORDERS[0] <= p <= ASYMPTOTIC_ORDERS[1]
    fs = SAFETY_ASYMPTOTIC if asymptotic else SAFETY_OTHERWISE
    return GridConvergence(h, values, "monotone", p, extrapolated, rel,
                           abs((extrapolated - f1) / extrapolated), fs * rel / (grow - 1.0),
                           fs, asymptotic, spread)


@dataclass(frozen=True)
class CriterionConvergence:
    """A life criterion's mesh study and the step's error of the case's mesh."""

    criterion: str  # e.g. "pinion maximum"
    key: str  # life.json's key of the life (or by_body's)
    grid: GridConvergence
    halved_step_life: float | None
    step_error: float | None  # |L(step/2) - L| / L
    step_share: float | None  # step error over step error + GCI


def criterion_convergence(criterion: str, key: str, h: tuple[float, float, float],
                          lives: tuple[Any, Any, Any], halved: Any) -> CriterionConvergence:
    grid = grid_convergence(h, lives)
    fine = lives[0]
    step = (abs(halved - fine) / fine if halved is not None and fine else None)
    share = (step / (step + grid.gci) if step is not None and grid.gci is not None
             and step + grid.gci > 0 else None)
    return CriterionConvergence(criterion, key, grid, halved, step, share)


# --------------------------------------------------------------------------------------
# the four runs
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StudyRun:
    """One life of the study: its name, folder, case data and run options."""

    name: str  # "case mesh", "mesh x 1.3", "mesh x 1.69", "step / 2"
    folder: str
    case: dict[str, Any]  # the case file's TOML data, element sizes scaled
    where: str
    opts: RunOptions
    contact_size_mm: float
    source: str | None = None  # the case file (what run.json names)


def scaled_mesh(data: dict[str, Any], factor: float, contact_size_mm: float,
                global_size_mm: float) -> dict[str, Any]:
    """The case data with its element sizes times ``factor`` (the bands unchanged)."""
    out = copy.deepcopy(data)
    mesh = out.setdefault("mesh", {})
    mesh["contact_size_mm"] = contact_size_mm * factor
    mesh["global_size_mm"] = global_size_mm * factor
    return out


def halved_step(opts: RunOptions) -> RunOptions:
    """The step of a life halved: dN auto's tolerance, or a fixed dN (even numbers)."""
    if opts.cycle_increment is None:
        return replace(opts, adaptive=replace(opts.adaptive,
                                              tolerance=opts.adaptive.tolerance / 2.0))
    if opts.cycle_increment < 2:
        raise InputError(f"--converge: --dN {opts.cycle_increment} cannot be halved")
    return replace(opts, cycle_increment=opts.cycle_increment // 2)


def study_runs(data: dict[str, Any], where: str, out_dir: Path, opts: RunOptions,
               contact_size_mm: float, global_size_mm: float) -> list[StudyRun]:
    """The case's life (in ``out_dir``), the two coarser meshes' and the halved step's
    (under ``out_dir/convergence``), the longest first so that the last ends soonest.
    The smoothing is as the case sets it on every mesh: one full pass per mesh by
    default. Holding its reach at the case's instead gives the coarser meshes one weaker
    pass, which leaves their node-to-node waves: measured on the seed, the three lives
    then spread over 11.3 % (largest wear) and 3.7 % (flank mean) against 1.1 % and
    0.14 % (docs/life.md)."""
    r = REFINEMENT_RATIO
    sub = out_dir / FOLDER
    runs = [StudyRun("step / 2", str(sub / "step_half"), copy.deepcopy(data), where,
                     halved_step(opts), contact_size_mm),
            StudyRun("case mesh", str(out_dir), copy.deepcopy(data), where, opts,
                     contact_size_mm)]
    for factor in (r, r * r):
        runs.append(StudyRun(f"mesh x {factor:.3g}", str(sub / f"mesh_x{factor:.3g}"),
                             scaled_mesh(data, factor, contact_size_mm, global_size_mm),
                             f"{where} (element sizes x {factor:.3g})", opts,
                             contact_size_mm * factor))
    return runs


def run_study_life(run: StudyRun, limit_mm: float, max_cycles: int | None,
                   ccx_path: str) -> dict[str, Any]:
    """One life of the study (a Dask task): its life.json as a dict, or its failure."""
    from ..ccx.solver import find_ccx
    from ..inputs.case import parse_case
    from .life import plan_life, run_life

    try:
        case = parse_case(run.case, where=run.where)
        case = replace(case, source=Path(run.source) if run.source else None)
        plan = plan_life(case, run.opts, limit_mm, max_cycles, until="wear")
        folder = Path(run.folder)
        folder.mkdir(parents=True, exist_ok=True)
        result = run_life(plan, folder, find_ccx(ccx_path, os.environ))
        return {"name": run.name, "ok": True, "life": asdict(result)}
    except GearwearError as err:
        return {"name": run.name, "ok": False, "message": one_line(err)}
    except Exception as err:  # a bug in one life must not lose the others' finished runs
        return {"name": run.name, "ok": False,
                "message": f"unexpected {type(err).__name__}: {one_line(err)}"}


def _said(got: dict[str, Any], say) -> None:
    life = got.get("life") or {}
    say(f"{got['name']}: " + (f"{life.get('updates')} updates, {life.get('runtime_s', 0):.0f} s"
                              if got["ok"] else got["message"]))


def run_study(runs: list[StudyRun], limit_mm: float, max_cycles: int | None,
              ccx_path: str, scheduler: str | None, workers: int,
              say=lambda line: None) -> dict[str, dict[str, Any]]:
    """The study's lives by name: on a Dask cluster, or one after the other in this
    process with ``workers`` = 0 (a sweep's point, itself a Dask task)."""
    out = {}
    if not scheduler and workers == 0:
        for run in runs:
            out[run.name] = run_study_life(run, limit_mm, max_cycles, ccx_path)
            _said(out[run.name], say)
        return out
    from dask.distributed import as_completed

    with dask_client(scheduler, workers) as client:
        futures = [client.submit(run_study_life, r, limit_mm, max_cycles, ccx_path,
                                 key=f"gearwear-converge-{r.name}", pure=False) for r in runs]
        for future in as_completed(futures):
            got = future.result()
            out[got["name"]] = got
            _said(got, say)
    return out


def converge_case(data: dict[str, Any], where: str, source: str | None, out_dir: Path,
                  opts: RunOptions, limit_mm: float, max_cycles: int | None, ccx_path: str,
                  workers: int = 2, say=lambda line: None) -> dict[str, Any]:
    """The four lives of a case given as its TOML data, the case's in ``out_dir``; its
    life.json gains the ``convergence`` block, which is returned, and convergence.png is
    drawn. The lives go to ``opts.scheduler``'s workers, else to a LocalCluster of
    ``workers`` (one ccx job each), or run in turn with ``workers`` = 0."""
    from ..inputs.case import parse_case
    from ..views.plots import plot_convergence

    case = parse_case(data, where=where)
    jobs = opts.jobs if opts.scheduler or workers == 0 else 1
    local = replace(opts, scheduler=None, jobs=jobs)
    runs = [replace(r, source=source) for r in
            study_runs(data, where, out_dir, local, case.mesh.contact_size_mm,
                       case.mesh.global_size_mm)]
    say(f"--converge: {len(runs)} lives ({', '.join(r.name for r in runs)})")
    results = run_study(runs, limit_mm, max_cycles, ccx_path, opts.scheduler, workers, say)
    block = convergence_block(runs, results)
    add_to_life_json(out_dir / "life.json", block)
    plot_convergence(block, out_dir / "convergence.png", f"{case.name}: life against mesh")
    return block


def converge_life(case_path: Path, out_dir: Path, opts: RunOptions, limit_mm: float,
                  max_cycles: int | None, ccx_path: str, say=lambda line: None
                  ) -> dict[str, Any]:
    """`gearwear life --converge`: :func:`converge_case` of a case file."""
    from ..inputs.case import read_toml

    data = read_toml(case_path, f"case file {case_path}", f"case file {case_path}")
    return converge_case(data, str(case_path), str(case_path), out_dir, opts, limit_mm,
                         max_cycles, ccx_path, 2, say)


# --------------------------------------------------------------------------------------
# the study's result
# --------------------------------------------------------------------------------------

CRITERIA = (("maximum", "life_cycles_fe_max"), ("flank mean", "life_cycles_fe_mean"))


def _lives_of(life: dict[str, Any], key: str, body: str | None) -> Any:
    return life.get(key) if body is None else life["by_body"][body].get(key)


def convergence_block(runs: list[StudyRun], results: dict[str, dict]) -> dict[str, Any]:
    """life.json's ``convergence``: the four lives, and each criterion's study (the
    pair's, and each flank's when both wear)."""
    failed = [f"{n}: {r['message']}" for n, r in results.items() if not r["ok"]]
    if failed:
        raise GearwearError("--converge: a life of the study failed: " + "; ".join(failed))
    grids = [r for r in runs if r.name != "step / 2"]
    h = tuple(r.contact_size_mm for r in grids)
    lives = {r.name: results[r.name]["life"] for r in runs}
    bodies = [None, *lives["case mesh"].get("by_body", {})]
    criteria = []
    for body in bodies:
        for label, key in CRITERIA:
            values = tuple(_lives_of(lives[r.name], key, body) for r in grids)
            halved = _lives_of(lives["step / 2"], key, body)
            name = f"{body} flank, {label}" if body else label
            criteria.append(asdict(criterion_convergence(name, key, h, values, halved)))
    return {"refinement_ratio": REFINEMENT_RATIO,
            "runs": [{"name": r.name, "folder": r.folder, "contact_size_mm": r.contact_size_mm,
                      "updates": lives[r.name]["updates"],
                      "runtime_s": lives[r.name]["runtime_s"],
                      "tolerance": (r.opts.adaptive.tolerance if r.opts.cycle_increment is None
                                    else None), "dN": r.opts.cycle_increment} for r in runs],
            "criteria": criteria}


def add_to_life_json(path: Path, block: dict[str, Any]) -> None:
    data = json.loads(path.read_text())
    data["convergence"] = block
    atomic_write(path, json.dumps(data, indent=2))


def _cycles(v: Any) -> str:
    return "-" if v is None else f"{v:,.0f}"


def _percent(v: Any) -> str:
    return "-" if v is None else f"{100.0 * v:.2f} %"


def convergence_lines(block: dict[str, Any]) -> list[str]:
    """The table `gearwear life --converge` prints: each criterion's three lives (the
    case's mesh first), order, extrapolated life, life +- GCI, and the step's error."""
    sizes = [r["contact_size_mm"] for r in block["runs"] if r["name"] != "step / 2"]
    lines = [f"mesh convergence (contact sizes {', '.join(f'{h:g}' for h in sizes)} mm; "
             f"r = {block['refinement_ratio']:g}) and the step halved",
             f"  {'criterion':<22}{'case mesh':>12}{'x r':>12}{'x r^2':>12}{'kind':>13}"
             f"{'p':>6}{'extrapolated':>14}{'GCI':>9}{'F_s':>6}{'step':>9}{'share':>8}"]
    for c in block["criteria"]:
        g = c["grid"]
        lines.append(f"  {c['criterion']:<22}" + "".join(f"{_cycles(v):>12}" for v in g["values"])
                     + f"{g['kind']:>13}"
                     + f"{'-' if g['order'] is None else format(g['order'], '.2f'):>6}"
                     + f"{_cycles(g['extrapolated']):>14}{_percent(g['gci']):>9}"
                     + f"{'-' if g['safety_factor'] is None else g['safety_factor']:>6}"
                     + f"{_percent(c['step_error']):>9}{_percent(c['step_share']):>8}")
    def banded(c: dict[str, Any]) -> str:
        g = c["grid"]
        band = (f"+- {_percent(g['gci'])} (F_s {g['safety_factor']:g})" if g["gci"] is not None
                else f"({g['kind']}: no GCI; the three lives spread over "
                     f"{_percent(g.get('spread'))})")
        return f"{c['criterion']} {_cycles(g['values'][0])} {band}"

    lines.append("  life +- GCI: " + "; ".join(banded(c) for c in block["criteria"]))
    lines.append("  F_s 1.25 where the observed order is within 0.5-3 (asymptotic), else 3; "
                 "no extrapolation where the three lives are not monotone")
    return lines


__all__ = ["CriterionConvergence", "GridConvergence", "REFINEMENT_RATIO", "StudyRun",
           "add_to_life_json", "converge_case", "converge_life", "convergence_block",
           "convergence_lines", "criterion_convergence", "grid_convergence", "halved_step",
           "observed_order", "run_study", "run_study_life", "scaled_mesh", "study_runs"]
