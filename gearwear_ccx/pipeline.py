"""The wear loop: N/dN cycles of (contact pass, Archard wear, smoothing, BDM mesh update).

One pass of a tooth pair through mesh is solved as a series of independent mesh
positions: both meshes are turned rigidly in Python to the position's roll angle and
CalculiX solves the small-strain contact problem there (2D plane strain; the pinion's rim
and sector sides turn with a rotation dof through linear MPCs, which works in 2D where
``*RIGID BODY`` does not). Positions are spaced so that the contact band moves a set
fraction of its Hertz half-width from one to the next, and run in parallel processes.
The sliding between positions comes from the positions themselves (see wear.py).

Everything a cycle produces is written to the run folder before the next cycle starts.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__
from .bdm import bdm_ccx, bdm_scipy, check_mesh_valid, min_scaled_jacobian, move_mesh
from .case import Case
from .deck import (
    PositionDeck,
    render_gear_meshes,
    render_position_deck,
    slab_for,
    through_thickness,
)
from .errors import InputError, MeshError
from .geometry import PairGeometry, pair_geometry
from .mesh import GearMesh, PairMesh, contact_layer, mesh_pair
from .results import read_dat_nodes, read_frd
from .solver import CcxInfo, SolverDivergence, run_ccx
from .vdi2736 import VdiResult, vdi_wear
from .wear import (
    PassField,
    SurfaceChain,
    archard_depth,
    oscillation_energy,
    outward_normals,
    pressure_slide_integral,
    project_on_polyline,
    smooth,
    surface_chains,
)

Progress = Callable[[str], None]


@dataclass(frozen=True)
class AdaptiveIncrement:
    """``--dN auto``: each geometry update's cycle increment from an error estimate.

    The wear loop is forward Euler on dh/dN = r(h): a step of dN cycles is off by about
    dN^2/2 |r'|. Keeping that below ``tolerance`` times the step's share of the final
    wear (about N |r| dN/N) gives dN <= 2 tolerance |r| / |r'|, and the profile then ends
    within about ``tolerance`` of the converged one. |r'| is taken as the secant from the
    first pass, |r_now - r_first| / (cycles done), on rates low-passed along the flank:
    a secant over a long baseline is not swamped by the pass-to-pass noise of the
    position grid (which a one-step difference is, once the flank has roughened), and as
    the wear rate settles while the flank runs in, it overestimates the current |r'|, so
    the increments err on the small side. The wear of a step is applied with a smaller
    increment instead (halved, up to 4 times: only the BDM is redone) when it would
    distort the mesh below ``min_element_quality`` or raise the roughness past
    ``max_roughness``, and the increment does not grow while the roughness does.
    """

    tolerance: float = 0.02  # relative L2 error of the final wear profile to aim at
    first_fraction: float = 1.0 / 16.0  # first increment as a fraction of N
    min_fraction: float = 1.0 / 100.0  # never below this fraction of N
    max_growth: float = 2.0  # an increment at most this times the previous one
    safety: float = 0.9
    last_stretch: float = 1.25  # the last step may be this much longer than wished

    def next_increment(self, previous: int, change_since_first: float, done: int,
                       total: int) -> int:
        """The increment after ``done`` cycles over which the (low-passed) wear rate
        changed by ``change_since_first`` (relative to the current rate), ending
        exactly at ``total``."""
        if change_since_first > 0.0:
            wish = self.safety * 2.0 * self.tolerance * done / change_since_first
        else:
            wish = self.max_growth * previous
        wish = min(max(wish, 0.25 * previous), self.max_growth * previous)
        return self.clip(wish, done, total)

    def clip(self, increment: float, done: int, total: int) -> int:
        """Bound an increment and split what is left evenly so the last step is not tiny;
        what is left within ``last_stretch`` of the increment is one step, not two short
        ones (measured on the seed: at tolerance 5 % the even split alone ended with two
        92k steps after a 185k one, an extra pass where the rate changes least)."""
        increment = max(increment, self.min_fraction * total, 1.0)
        left = total - done
        if left <= self.last_stretch * increment:
            return left
        steps = max(1, math.ceil(left / increment - 1e-9))
        return max(1, round(left / steps))


@dataclass(frozen=True)
class RunOptions:
    """Settings of one wear run that are not part of the case."""

    cycle_increment: int | None  # None: adaptive (``adaptive``)
    jobs: int = 2  # ccx processes in parallel (positions are independent)
    threads: int = 1  # threads per ccx process
    keep_work: bool = False  # keep every position's deck and results
    retry_divergence: bool = True
    resume: bool = False  # continue a run folder from its last finished cycle
    adaptive: AdaptiveIncrement = AdaptiveIncrement()  # used when cycle_increment is None

    @property
    def increment_label(self) -> str:
        return "auto" if self.cycle_increment is None else str(self.cycle_increment)


@dataclass(frozen=True)
class Position:
    index: int
    g_mm: float
    roll_rad: float


@dataclass(frozen=True)
class PositionResult:
    """Contact solution of one position, reduced to what the wear needs."""

    position: Position
    angle_rad: float  # elastic rotation of the pinion under the torque
    pressure: dict[int, float]  # CPRESS at pinion contact nodes
    slave_displacement: dict[int, tuple[float, float]]
    master_displacement: dict[int, tuple[float, float]]
    iterations: int
    wall_s: float
    attempts: int  # ccx runs this position took (more than 1: diverged and retried)


@dataclass
class CycleRecord:
    cycle: int
    cycles_done: int
    positions: int
    ccx_runs: int
    ccx_wall_s: float
    iterations: int
    max_wear_mm: float
    max_wear_raw_mm: float
    min_scaled_jacobian: float
    mean_angle_mrad: float
    wall_s: float
    max_pressure_MPa: float = float("nan")
    retries: int = 0  # positions that needed smaller increments
    error_vs_vdi: float = float("nan")
    oscillation_ratio: float = float("nan")  # 2nd-difference energy of applied wear / VDI's
    oscillation_ratio_raw: float = float("nan")  # same for the unsmoothed accumulated wear
    cycle_increment: int = 0  # load cycles this update stands for (dN)
    rate_change: float = float("nan")  # relative change of the wear rate since the first pass
    increment_cuts: int = 0  # halvings of dN after a distorted BDM mesh (adaptive dN only)


@dataclass
class RunSummary:
    case: str
    version: str
    cycle_increment: int | str  # "auto": adaptive, see history.csv for each update's dN
    cycles: int
    n_cycles: int
    rigid_master: bool
    runtime_s: float
    ccx_runs: int
    counts: dict[str, int]
    settings: dict
    error_vs_vdi: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------------------
# positions
# --------------------------------------------------------------------------------------

def hertz_half_width_mm(case: Case, geo: PairGeometry, g_mm: float) -> float:
    """Hertz half-width of the line contact at g for the full normal force (plane strain)."""
    loa = geo.line_of_action
    rho1, rho2 = g_mm, loa.length_T1T2_mm - g_mm
    r_eff = rho1 * rho2 / (rho1 + rho2)
    e1, e2 = case.pinion_material, case.gear_material
    inv_e = ((1 - e1.poisson_ratio**2) / e1.youngs_modulus_MPa
             + (1 - e2.poisson_ratio**2) / e2.youngs_modulus_MPa)
    f_per_b = case.torque_Nmm / geo.pinion.base_radius_mm / case.face_width_mm
    return math.sqrt(4.0 * f_per_b * r_eff * inv_e / math.pi)


def friction_load_factor(geo: PairGeometry, g_mm: float, mu: float) -> float:
    """Normal force with Coulomb friction over the frictionless one, pinion driving.

    The friction force lies along the common tangent; its lever arm about the pinion
    centre is g (the tangent through the contact point passes g from O1 along the line of
    action). Power balance fixes its sign: it opposes the pinion's torque in the recess
    (g > g_C) and adds to it in the approach, so with the torque T given
    F_n = T / (r_b1 -+ mu g). The contact solves stay frictionless (the static positions
    would not see the macroscopic slide); this carries friction's effect on the normal
    load, not the tangential traction's on the stresses.
    """
    r_b1 = geo.pinion.base_radius_mm
    sign = -1.0 if g_mm < geo.line_of_action.g_C_mm else 1.0
    return r_b1 / (r_b1 + sign * mu * g_mm)


def pass_positions(case: Case, geo: PairGeometry, offset: float = 0.0) -> list[Position]:
    """Roll positions from A to E, the band moving ``band_step_fraction`` half-widths each.

    The band travels along the pinion flank by g per radian of roll; the step uses the
    larger of the Hertz half-width and the contact element size, so a band narrower than
    an element is still sampled at every node. ``offset`` (0..1) shifts the interior
    positions by that fraction of a step (A and E stay): successive wear cycles use other
    offsets, so the small imprint of the position grid on the wear does not add up
    coherently from cycle to cycle.
    """
    loa = geo.line_of_action
    frac = case.wear.band_step_fraction
    h = case.mesh.contact_size_mm

    def step(g: float) -> float:
        step_flank = frac * max(hertz_half_width_mm(case, geo, g), h)
        return geo.pinion.base_radius_mm * step_flank / g

    gs = [loa.g_A_mm]
    g = loa.g_A_mm + offset * step(loa.g_A_mm)
    if offset > 0.0:
        gs.append(g)
    while g < loa.g_E_mm:
        g = min(g + step(g), loa.g_E_mm)
        gs.append(g)
    return [Position(i, float(g), geo.pinion_roll_for_g(float(g))) for i, g in enumerate(gs)]


GOLDEN_FRACTION = (math.sqrt(5.0) - 1.0) / 2.0


def cycle_offset(cycle: int, stagger: bool) -> float:
    """Offset of the position grid in a cycle: evenly spread by the golden ratio."""
    return (cycle - 1) * GOLDEN_FRACTION % 1.0 if stagger else 0.0


def _rotate_about(xy: np.ndarray, angle: float, center: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    rel = xy - np.asarray(center)
    return np.column_stack([c * rel[:, 0] - s * rel[:, 1],
                            s * rel[:, 0] + c * rel[:, 1]]) + np.asarray(center)


def initial_angle_guess(case: Case, geo: PairGeometry) -> float:
    """Rough pinion rotation under the torque, only to start the contact step.

    From a mesh stiffness of 14 N/(mm um) for steel pairs (ISO 6336 order of magnitude),
    scaled by the pair's mean modulus; the solved angles replace it after the first batch.
    """
    e1 = case.pinion_material.youngs_modulus_MPa
    e2 = case.gear_material.youngs_modulus_MPa
    c_prime = 14.0e3 * (2.0 / (1.0 / e1 + 1.0 / e2)) / 210000.0  # N/mm per mm
    f_per_b = case.torque_Nmm / geo.pinion.base_radius_mm / case.face_width_mm
    return 2.0 * f_per_b / c_prime / geo.pinion.base_radius_mm


# --------------------------------------------------------------------------------------
# one pass
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Scene:
    """What stays fixed during a run: geometry, meshes at roll 0, chains, sets."""

    case: Case
    geo: PairGeometry
    pinion0: GearMesh  # original pinion mesh (body frame = roll 0 placement)
    gear: GearMesh
    rigid_master: bool
    slave_chains: list[SurfaceChain]
    master_chains: list[SurfaceChain]
    rotation_node: int
    reference_chain: int  # the slave chain of pinion tooth 0, whose full pass is solved


def _position_result(scene: _Scene, pos: Position, pinion: GearMesh, work: Path,
                     ccx: CcxInfo, guess: float, opts: RunOptions,
                     progress: Progress | None) -> PositionResult:
    case, geo = scene.case, scene.geo
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    p_xy = _rotate_about(pinion.coordinates, pos.roll_rad, pinion.center)
    g_xy = _rotate_about(scene.gear.coordinates, -pos.roll_rad * z1 / z2, scene.gear.center)
    placed_p = replace(pinion, coordinates=p_xy)
    placed_g = replace(scene.gear, coordinates=g_xy)
    work.mkdir(parents=True, exist_ok=True)
    thickness = case.mesh.slab_thickness_mm
    slab = slab_for([placed_p, placed_g], thickness) if thickness > 0 else None
    (work / "mesh.inp").write_text(render_gear_meshes([placed_p, placed_g], case.name,
                                                      pos.roll_rad, slab=slab))
    driven_ids = np.unique(np.concatenate([pinion.node_sets["RIM"], pinion.node_sets["SIDES"]]))
    d_xy = p_xy[np.searchsorted(pinion.node_ids, driven_ids)] - np.asarray(pinion.center)
    if slab is not None:  # every layer of the rim turns with the angle
        driven_ids, source = through_thickness(pinion, driven_ids, slab)
        d_xy = p_xy[np.searchsorted(pinion.node_ids, source)] - np.asarray(pinion.center)
    torque = (case.torque_Nmm / case.face_width_mm
              * friction_load_factor(geo, pos.g_mm, case.wear.friction_coefficient))
    # Attempts: the contact step closes the gap with a prescribed angle; too small an angle
    # leaves it open and the load step singular, too large only costs iterations. On
    # divergence, retry with a larger angle and smaller increments (bounded).
    attempts = [(1.0, 1.0), (1.5, 0.5), (2.5, 0.25)] if opts.retry_divergence else [(1.0, 1.0)]
    for attempt, (angle_factor, increment) in enumerate(attempts):
        spec = PositionDeck(
            case_name=case.name, position=pos.index, roll_rad=pos.roll_rad, g_mm=pos.g_mm,
            mesh_file="mesh.inp", rotation_node=scene.rotation_node,
            pinion_center=pinion.center,
            driven_nodes=[(int(n), float(x), float(y)) for n, (x, y) in zip(driven_ids, d_xy,
                                                                             strict=True)],
            pinion_material=case.pinion_material, gear_material=case.gear_material,
            rigid_master=scene.rigid_master, torque_Nmm_per_mm=torque,
            initial_angle_rad=guess * angle_factor,
            contact_stiffness_N_per_mm3=case.wear.contact_stiffness_N_per_mm3,
            increment=increment, slab_thickness_mm=thickness,
        )
        (work / "pos.inp").write_text(render_position_deck(spec))
        try:
            run = run_ccx(ccx, work / "pos.inp", threads=opts.threads,
                          step_name=f"contact position {pos.index} (g = {pos.g_mm:.3f} mm)")
            break
        except SolverDivergence:
            if attempt == len(attempts) - 1:
                raise
            if progress:
                progress(f"  position {pos.index}: diverged, retrying with increments of "
                         f"{attempts[attempt + 1][1]:g} and a larger start angle")
    contact = read_frd(run.frd_path, names=["CONTACT"])[-1]
    disp = [b for b in read_frd(run.frd_path, names=["DISP"]) if b.step == contact.step][-1]
    cp = contact.column("CPRESS")
    pressure = {int(n): float(v) for n, v in zip(contact.node_ids, cp, strict=True) if v > 0}
    uvals = {int(n): (float(u[0]), float(u[1])) for n, u in zip(disp.node_ids, disp.values,
                                                                  strict=True)}
    slave_ids = set(int(n) for n in pinion.node_sets["CONTACT"])
    slave_u = {n: uvals.get(n, (0.0, 0.0)) for n in slave_ids}
    master_u = {} if scene.rigid_master else {
        int(n): uvals.get(int(n), (0.0, 0.0)) for n in scene.gear.node_sets["CONTACT"]}
    rot = [b for b in read_dat_nodes(run.dat_path, "PINION_ROTATION")
           if b.quantity.startswith("displacement")]
    angle = float(rot[-1].values[0, 0])
    if not opts.keep_work:
        shutil.rmtree(work, ignore_errors=True)
    return PositionResult(pos, angle, {n: p for n, p in pressure.items() if n in slave_ids},
                          slave_u, master_u, run.n_iterations, run.wall_s, attempt + 1)


START_ANGLE_MARGIN = 1.2  # start the contact step a little past the expected angle


def solve_pass(scene: _Scene, pinion: GearMesh, positions: list[Position], work: Path,
               ccx: CcxInfo, opts: RunOptions, progress: Progress | None,
               cycle_label: str,
               angle_hint: tuple[np.ndarray, np.ndarray] | None = None
               ) -> list[PositionResult]:
    """Solve every position; batches of ``jobs`` run in parallel.

    The contact step starts from ``angle_hint`` (g, angle) of the previous cycle at the
    same g (wear adds to the angle: material removed must be turned through) or, in the
    first cycle, from the angle of the batch before (a stiffness estimate at first).
    """
    results: list[PositionResult] = []
    estimate = initial_angle_guess(scene.case, scene.geo)
    jobs = max(1, opts.jobs)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for start in range(0, len(positions), jobs):
            batch = positions[start:start + jobs]
            if angle_hint is not None:
                base = [float(np.interp(p.g_mm, *angle_hint)) for p in batch]
            elif results:
                base = [results[-1].angle_rad] * len(batch)
            else:
                base = [estimate] * len(batch)
            guesses = [START_ANGLE_MARGIN * b for b in base]
            futures = [pool.submit(_position_result, scene, p, pinion,
                                   work / f"pos_{p.index:03d}", ccx, gu, opts, progress)
                       for p, gu in zip(batch, guesses, strict=True)]
            for fut in futures:
                r = fut.result()
                results.append(r)
                if progress:
                    progress(f"  {cycle_label} position {r.position.index + 1}/{len(positions)}"
                             f" g = {r.position.g_mm:7.3f} mm: {r.iterations} iterations, "
                             f"{r.wall_s:.1f} s, p_max {max(r.pressure.values(), default=0):.1f}"
                             f" MPa, angle {r.angle_rad * 1e3:.3f} mrad")
    return results


def _chain_xy(mesh: GearMesh, chain: SurfaceChain) -> np.ndarray:
    return mesh.coordinates[np.searchsorted(mesh.node_ids, chain.node_ids)]


def pass_fields(scene: _Scene, pinion: GearMesh, results: list[PositionResult],
                chains: list[SurfaceChain] | None = None) -> list[PassField]:
    """Pressure and master coordinate of the nodes of each slave chain (default: all) at
    every position."""
    geo = scene.geo
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    gear = scene.gear
    masters = []
    for mc in scene.master_chains:
        xy0 = _chain_xy(gear, mc)
        masters.append((mc, xy0, mc.arc_length(xy0)))
    fields = []
    for chain in scene.slave_chains if chains is None else chains:
        xy_body = _chain_xy(pinion, chain)
        s = chain.arc_length(xy_body)
        n_pos, n = len(results), len(chain.node_ids)
        pressure = np.zeros((n_pos, n))
        xi = np.zeros((n_pos, n))
        for k, r in enumerate(results):
            u = np.array([r.slave_displacement.get(int(i), (0.0, 0.0)) for i in chain.node_ids])
            placed = _rotate_about(xy_body, r.position.roll_rad, pinion.center) + u
            # into the gear's body frame (roll 0 placement)
            in_gear = _rotate_about(placed, r.position.roll_rad * z1 / z2, gear.center)
            best = np.full(n, np.inf)
            for ci, (mc, xy0, arc0) in enumerate(masters):
                if scene.rigid_master:
                    poly = xy0
                else:
                    ug = np.array([r.master_displacement.get(int(i), (0.0, 0.0))
                                   for i in mc.node_ids])
                    poly = xy0 + _rotate_about(ug, r.position.roll_rad * z1 / z2, (0.0, 0.0))
                xi_c, dist = project_on_polyline(in_gear, poly, arc0)
                better = dist < best
                best = np.where(better, dist, best)
                # separate master teeth: offset coordinates so jumps never count as slides
                xi[k] = np.where(better, xi_c + 1.0e4 * ci, xi[k])
            pressure[k] = [r.pressure.get(int(i), 0.0) for i in chain.node_ids]
        fields.append(PassField(s_mm=s, roll_rad=np.array([r.position.roll_rad for r in results]),
                                pressure=pressure, master_coordinate=xi))
    return fields


# --------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------

def flank_g(geo: PairGeometry, xy_body: np.ndarray, center=(0.0, 0.0)) -> np.ndarray:
    """g of pinion flank points from their radius: g = sqrt(r^2 - r_b^2)."""
    r = np.hypot(*(xy_body - np.asarray(center)).T)
    return np.sqrt(np.maximum(r**2 - geo.pinion.base_radius_mm**2, 0.0))


def vdi_band_mask(geo: PairGeometry, g: np.ndarray) -> np.ndarray:
    """Comparison band: the path A..E without its outer 10 % at each end and without
    +-5 % of its length around the pitch point."""
    loa = geo.line_of_action
    length = loa.g_E_mm - loa.g_A_mm
    inner = (g >= loa.g_A_mm + 0.1 * length) & (g <= loa.g_E_mm - 0.1 * length)
    return inner & (np.abs(g - loa.g_C_mm) > 0.05 * length)


def relative_l2(g: np.ndarray, fe: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> float:
    """sqrt(int (fe - ref)^2 dg / int ref^2 dg) over the masked points (trapezoid weights)."""
    order = np.argsort(g)
    g, fe, ref, mask = g[order], fe[order], ref[order], mask[order]
    w = np.zeros_like(g)
    dg = np.diff(g)
    w[:-1] += dg / 2
    w[1:] += dg / 2
    w = np.where(mask, w, 0.0)
    ref = np.where(mask, ref, 0.0)
    fe = np.where(mask, fe, 0.0)
    den = np.sum(w * ref**2)
    return float(np.sqrt(np.sum(w * (fe - ref) ** 2) / den)) if den > 0 else float("nan")


def profile_errors(geo: PairGeometry, g_mm: np.ndarray, wear_mm: np.ndarray,
                   ref_g_mm: np.ndarray, ref_wear_mm: np.ndarray,
                   ref_in_band: np.ndarray) -> dict[str, float]:
    """Errors of a flank wear profile against a reference profile (both on the involute,
    any node spacing): the profile is interpolated linearly in g onto the reference nodes.

    relative_l2_band: over the VDI comparison band; max_band: largest deviation in the band
    over the band's largest reference wear; pitch: deviation at C over that largest wear
    (the wear is near zero at C); root: relative deviation where the band starts on the
    root side (10 % of the path above A).
    """
    order = np.argsort(g_mm)
    g, w = np.asarray(g_mm)[order], np.asarray(wear_mm)[order]
    o_ref = np.argsort(ref_g_mm)
    rg, rw = np.asarray(ref_g_mm)[o_ref], np.asarray(ref_wear_mm)[o_ref]
    band = np.asarray(ref_in_band, dtype=bool)[o_ref]
    at_ref = np.interp(rg, g, w)
    peak = float(np.max(rw[band]))
    loa = geo.line_of_action
    g_root = loa.g_A_mm + 0.1 * (loa.g_E_mm - loa.g_A_mm)
    ref_root = float(np.interp(g_root, rg, rw))
    return {
        "relative_l2_band": relative_l2(rg, at_ref, rw, band),
        "max_band": float(np.max(np.abs(at_ref - rw)[band]) / peak),
        "pitch": float(abs(np.interp(loa.g_C_mm, g, w) - np.interp(loa.g_C_mm, rg, rw)) / peak),
        "root": float(abs(np.interp(g_root, g, w) - ref_root) / ref_root),
    }


def build_scene(case: Case, geo: PairGeometry | None = None) -> tuple[_Scene, PairMesh]:
    geo = geo or pair_geometry(case.pair)
    pm = mesh_pair(case, 0.0, geo)
    rigid = case.master_is_rigid()
    if rigid:  # a held master needs only the elements under its contact faces
        pm = replace(pm, gear=contact_layer(pm.gear))
    slave = surface_chains(pm.pinion, "CONTACT")
    master = surface_chains(pm.gear, "CONTACT")
    rot_node = pm.counts()["nodes"] + 1
    tooth0 = set(pm.pinion.node_sets["FLANK_0"].tolist())
    ref = next(i for i, ch in enumerate(slave) if tooth0 & set(ch.node_ids.tolist()))
    return _Scene(case, geo, pm.pinion, pm.gear, rigid, slave, master, rot_node, ref), pm


def _write_vtu(path: Path, mesh: GearMesh, wear_vec: np.ndarray, wear_raw: np.ndarray) -> None:
    import meshio

    from .mesh import MESHIO_TYPES

    points = np.column_stack([mesh.coordinates, np.zeros(mesh.n_nodes)])
    cells = [(MESHIO_TYPES[t], conn - mesh.node_ids[0]) for t, conn in mesh.elements.items()]
    meshio.Mesh(points, cells, point_data={
        "wear": np.column_stack([wear_vec, np.zeros(mesh.n_nodes)]),
        "wear_depth_mm": np.linalg.norm(wear_vec, axis=1),
        "wear_raw_depth_mm": np.linalg.norm(wear_raw, axis=1),
    }).write(path)


def _write_pvd(path: Path, files: list[tuple[float, str]]) -> None:
    rows = "\n".join(f'    <DataSet timestep="{t:g}" file="{f}"/>' for t, f in files)
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                    f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def run_fingerprint(case: Case, cycle_increment: int | dict | None) -> str:
    """Hash of everything that decides a run's results (the case and dN, or the adaptive
    settings), for --resume."""
    data = asdict(replace(case, source=None))
    text = json.dumps({"case": data, "dN": cycle_increment}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _save_state(path: Path, **arrays) -> None:
    """Write the cycle's state to a temporary file and rename it: a kill never leaves a
    half-written state behind."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path)


def _check_run_folder(out_dir: Path, fingerprint: str, resume: bool) -> dict | None:
    """The saved state to resume from, or None for a fresh run; refuse a mismatch."""
    state_path = out_dir / "state.npz"
    run_json = out_dir / "run.json"
    if not state_path.is_file():
        return None
    with np.load(state_path, allow_pickle=False) as st:
        state = {k: st[k] for k in st.files}
    done = int(state["cycle"])
    if not resume:
        raise InputError(f"{out_dir} already holds a run with {done} finished cycle(s): pass "
                         "--resume to continue it, or give another --out")
    info = json.loads(run_json.read_text()) if run_json.is_file() else {}
    if info.get("fingerprint") != fingerprint:
        raise InputError(f"--resume: {out_dir} was run with a different case or cycle "
                         "increment; resume it with the case it was started with, or give "
                         "another --out")
    if info.get("version") != __version__:
        raise InputError(f"--resume: {out_dir} was run by gearwear {info.get('version')}, this "
                         f"is {__version__}; finish it with that version or start afresh")
    return state


def lowpass(s_mm: np.ndarray, values: np.ndarray, sigma_mm: float,
            use: np.ndarray | None = None) -> np.ndarray:
    """Gaussian-weighted mean along the flank of the ``use`` nodes (default all; weights
    renormalised, so values outside, e.g. tip-corner peaks, do not leak in)."""
    w = np.exp(-0.5 * ((s_mm[:, None] - s_mm[None, :]) / sigma_mm) ** 2)
    if use is not None:
        w = w * np.asarray(use, dtype=float)[None, :]
    return (w @ values) / np.maximum(w.sum(axis=1), 1e-300)


def _on_involute(geo: PairGeometry, radius_mm: np.ndarray) -> np.ndarray:
    """Pinion flank points on the involute (where VDI 2736 is defined): form to tip."""
    return ((radius_mm < geo.pinion.tip_radius_mm - 1e-6)
            & (radius_mm >= geo.pinion.form_radius_mm - 1e-6))


def _original_flank(scene: _Scene, geo: PairGeometry, chain: SurfaceChain
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where a slave chain's nodes sit on the unworn flank: coordinates, g, radius and
    whether they are on the involute (the frame every wear profile is reported in)."""
    xy = _chain_xy(scene.pinion0, chain)
    g = flank_g(geo, xy, scene.pinion0.center)
    r = np.hypot(*(xy - np.asarray(scene.pinion0.center)).T)
    return xy, g, r, _on_involute(geo, r)


def _band_l2_weights(geo: PairGeometry, scene: _Scene) -> tuple[np.ndarray, np.ndarray]:
    """g and the VDI band mask of the reference chain's nodes (original mesh)."""
    _, g, _, on_involute = _original_flank(scene, geo, scene.slave_chains[scene.reference_chain])
    return g, on_involute & vdi_band_mask(geo, g)


@dataclass
class _WornState:
    """What a geometry update produces: accumulated and applied wear, the moved mesh."""

    raw: list[np.ndarray]
    smoothed: list[np.ndarray]
    pinion: GearMesh
    quality: float


def _apply_wear(scene: _Scene, pinion: GearMesh, raw: list[np.ndarray],
                rate_ref: np.ndarray, s_ref: np.ndarray, dn: int, bdm_dir: Path,
                ccx: CcxInfo, opts: RunOptions, what: str) -> _WornState:
    """Add dn cycles of the pass's wear rate to the accumulated wear, smooth a copy and
    move the original mesh to it with the BDM; raise MeshError on an inverted element."""
    case = scene.case
    ref = scene.reference_chain
    new_raw, smoothed = [], []
    for i, chain in enumerate(scene.slave_chains):
        # every tooth goes through the same pass: the reference tooth's wear, by arc
        # length from the root end, applies to the other teeth of the sector too
        xy = _chain_xy(pinion, chain)
        rate = rate_ref if i == ref else np.interp(chain.arc_length(xy), s_ref, rate_ref)
        normals = outward_normals(pinion, chain, xy)
        new_raw.append(raw[i] - (rate * dn)[:, None] * normals)
        smoothed.append(smooth(new_raw[i], scene.slave_chains[i], case.wear.smoothing_passes,
                               case.wear.smoothing))
    ids = np.concatenate([ch.node_ids for ch in scene.slave_chains])
    prescribed = np.vstack(smoothed)
    if case.wear.bdm_solver == "scipy":
        disp = bdm_scipy(scene.pinion0, ids, prescribed)
    else:
        disp = bdm_ccx(scene.pinion0, ids, prescribed, bdm_dir, ccx.path, case.name,
                       threads=opts.threads)
    moved = move_mesh(scene.pinion0, disp)
    check_mesh_valid(moved, what)
    return _WornState(new_raw, smoothed, moved, min_scaled_jacobian(moved))


MAX_INCREMENT_CUTS = 4


def run_wear(case: Case, opts: RunOptions, out_dir: Path, ccx: CcxInfo,
             progress: Progress | None = None) -> RunSummary:
    """Run the case's load cycles in geometry updates of dN cycles (fixed, or chosen by
    ``opts.adaptive`` when ``opts.cycle_increment`` is None) into ``out_dir``."""
    t_start = time.perf_counter()
    fixed_dn = opts.cycle_increment
    adaptive = opts.adaptive if fixed_dn is None else None
    if fixed_dn is not None and case.cycles % fixed_dn:
        raise InputError(f"cycle increment {fixed_dn} does not divide the case's {case.cycles} "
                         "cycles; use a divisor")
    total = case.cycles
    out_dir.mkdir(parents=True, exist_ok=True)
    fingerprint = run_fingerprint(case, fixed_dn if adaptive is None
                                  else {"auto": asdict(adaptive)})
    saved = _check_run_folder(out_dir, fingerprint, opts.resume)
    scene, pm = build_scene(case)
    geo = scene.geo
    positions = pass_positions(case, geo, 0.0)
    vdi = vdi_wear(case, geo=geo)
    g_ref, band_ref = _band_l2_weights(geo, scene)
    # the rate change is judged on profiles low-passed (within the band) over a position
    # step: the position grid, staggered from pass to pass, leaves noise on that scale in
    # each pass's rate that averages out in the accumulated wear and is no error of dN
    sigma = max(hertz_half_width_mm(case, geo, geo.line_of_action.g_C_mm),
                case.mesh.contact_size_mm) * max(1.0, case.wear.band_step_fraction)
    (out_dir / "cycles").mkdir(exist_ok=True)
    _atomic_write(out_dir / "run.json", json.dumps(
        {"fingerprint": fingerprint, "version": __version__, "case": case.name,
         "case_file": str(case.source) if case.source else None,
         "cycle_increment": opts.increment_label,
         "adaptive": asdict(adaptive) if adaptive else None}, indent=2))
    notes = list(pm.notes)
    ratio = case.gear_material.youngs_modulus_MPa / case.pinion_material.youngs_modulus_MPa
    notes.append(f"gear (master) modelled as rigid: E_gear/E_pinion = {ratio:.0f}"
                 if scene.rigid_master else "gear (master) modelled as elastic, rim held")
    if progress:
        c = pm.counts()
        plan = (f"dN = {fixed_dn:,} ({total // fixed_dn} cycles)" if adaptive is None else
                f"dN auto (tolerance {adaptive.tolerance:g})")
        progress(f"{case.name}: {plan}, {len(positions)} positions "
                 f"per pass, pinion {c['pinion_elements']} elements / {c['pinion_nodes']} "
                 f"nodes; {notes[-1]}")
    kw = case.pinion_material.wear_coefficient_mm3_per_Nmm
    chains = scene.slave_chains
    n_nodes = [len(ch.node_ids) for ch in chains]
    raw = [np.zeros((n, 2)) for n in n_nodes]  # accumulated unsmoothed wear vectors
    ids = np.concatenate([ch.node_ids for ch in chains])
    pinion = scene.pinion0
    history: list[CycleRecord] = []
    vtu_files: list[tuple[float, str]] = []
    ccx_runs = 0
    cycle = 0
    done = 0
    hint: tuple[np.ndarray, np.ndarray] | None = None  # (g, angle) of the last pass
    rate_first: np.ndarray | None = None  # wear per load cycle of the first pass (ref chain)
    dn_prev = 0
    if saved is not None:
        hint = (saved["hint_g"], saved["hint_angle"])
        cycle = int(saved["cycle"])
        flat = saved["raw"]
        raw = list(np.split(flat, np.cumsum(n_nodes)[:-1]))
        pinion = replace(scene.pinion0, coordinates=saved["coordinates"])
        history = [CycleRecord(**row) for row in json.loads(str(saved["history"]))]
        vtu_files = [tuple(v) for v in json.loads(str(saved["vtu_files"]))]
        ccx_runs = int(saved["ccx_runs"])
        done = history[-1].cycles_done
        dn_prev = history[-1].cycle_increment
        rate_first = saved["rate_first"] if "rate_first" in saved else None
        if progress:
            progress(f"resuming after cycle {cycle} ({done:,} of {total:,} load cycles)")
    while done < total:
        cycle += 1
        t_cycle = time.perf_counter()
        label = (f"cycle {cycle}/{total // fixed_dn}" if adaptive is None
                 else f"cycle {cycle} (from {done:,} load cycles)")
        positions = pass_positions(case, geo, cycle_offset(cycle, case.wear.stagger_positions))
        results = solve_pass(scene, pinion, positions, out_dir / "work" / f"cycle_{cycle:03d}",
                             ccx, opts, progress, label, hint)
        hint = (np.array([r.position.g_mm for r in results]),
                np.array([r.angle_rad for r in results]))
        pass_runs = sum(r.attempts for r in results)
        ccx_runs += pass_runs
        (ref_field,) = pass_fields(scene, pinion, results, [chains[scene.reference_chain]])
        integral, _ = pressure_slide_integral(ref_field, case.wear.quadrature)
        rate = archard_depth(integral, kw, 1.0)  # mm per load cycle on the reference flank
        lp_rate = lowpass(ref_field.s_mm, rate, sigma, band_ref)
        rate_change = (relative_l2(g_ref, lowpass(ref_field.s_mm, rate_first, sigma, band_ref),
                                   lp_rate, band_ref)
                       if rate_first is not None else float("nan"))
        if adaptive is None:
            dn = fixed_dn
        elif rate_first is None:
            dn = adaptive.clip(adaptive.first_fraction * total, done, total)
        else:
            dn = adaptive.next_increment(dn_prev, rate_change, done, total)
            if (len(history) >= 2 and history[-1].oscillation_ratio
                    > history[-2].oscillation_ratio):
                # a growing roughness (seed Fig. 11) is node-scale, which the low-passed
                # rate change does not see: do not let the increment grow meanwhile
                dn = min(dn, adaptive.clip(dn_prev, done, total))
        cuts = 0
        while True:
            profile = None  # of this attempt, kept for the outputs when it is accepted
            try:
                worn = _apply_wear(scene, pinion, raw, rate, ref_field.s_mm, dn,
                                   out_dir / "work" / f"bdm_{cycle:03d}", ccx, opts,
                                   f"the worn pinion mesh after cycle {cycle}")
                if adaptive is None:
                    break
                profile = wear_profile(scene, geo, chains, worn.smoothed, worn.raw, vdi,
                                       (done + dn) / total)
                rough, _ = oscillation_ratios(profile, scene.reference_chain)
                rising = not history or rough > history[-1].oscillation_ratio
                if worn.quality < case.wear.min_element_quality:
                    reason = f"minimum scaled Jacobian {worn.quality:.3f}"
                elif rough > case.wear.max_roughness and rising:
                    reason = f"roughness {rough:.1f} > wear.max_roughness"
                else:
                    break
            except MeshError as err:
                if adaptive is None:
                    raise
                reason = str(err).split(":")[0]
            smaller = adaptive.clip(dn / 2, done, total)
            if cuts == MAX_INCREMENT_CUTS or smaller >= dn:
                raise MeshError(f"the worn mesh degrades after cycle {cycle} even with dN = "
                                f"{dn:,} ({reason}; results up to cycle {cycle - 1} are in "
                                f"{out_dir}): use a coarser contact mesh or more smoothing")
            cuts += 1
            if progress:
                progress(f"  {label}: {reason} with dN = {dn:,}, cutting it to {smaller:,}")
            dn = smaller
        bdm_runs = cuts + 1 if case.wear.bdm_solver == "ccx" else 0
        ccx_runs += bdm_runs
        raw, smoothed, pinion, quality = worn.raw, worn.smoothed, worn.pinion, worn.quality
        done += dn
        dn_prev = dn
        if rate_first is None:
            rate_first = rate
        # per-cycle outputs, written before the next cycle starts
        disp_prescribed = np.vstack(smoothed)
        wear_vec = np.zeros((scene.pinion0.n_nodes, 2))
        wear_raw_all = np.zeros_like(wear_vec)
        rows = np.searchsorted(scene.pinion0.node_ids, ids)
        wear_vec[rows] = disp_prescribed
        wear_raw_all[rows] = np.vstack(raw)
        vtu = f"cycles/cycle_{cycle:03d}.vtu"
        _write_vtu(out_dir / vtu, pinion, wear_vec, wear_raw_all)
        vtu_files.append((done, vtu))
        _write_pvd(out_dir / "wear.pvd", vtu_files)
        if profile is None:
            profile = wear_profile(scene, geo, chains, smoothed, raw, vdi, done / total)
        err = relative_l2(profile["g_mm"].to_numpy(), profile["wear_mm"].to_numpy(),
                          profile["vdi_wear_mm"].to_numpy(),
                          profile["in_band"].to_numpy())
        osc, osc_raw = oscillation_ratios(profile, scene.reference_chain)
        rec = CycleRecord(
            cycle=cycle, cycles_done=done, positions=len(positions),
            ccx_runs=pass_runs + bdm_runs,
            ccx_wall_s=sum(r.wall_s for r in results),
            iterations=sum(r.iterations for r in results),
            max_wear_mm=float(np.max(np.linalg.norm(disp_prescribed, axis=1))),
            max_wear_raw_mm=float(max(np.max(np.linalg.norm(r_, axis=1)) for r_ in raw)),
            min_scaled_jacobian=quality,
            mean_angle_mrad=float(np.mean([r.angle_rad for r in results]) * 1e3),
            wall_s=time.perf_counter() - t_cycle, error_vs_vdi=err,
            oscillation_ratio=osc, oscillation_ratio_raw=osc_raw,
            max_pressure_MPa=max(max(r.pressure.values(), default=0.0) for r in results),
            retries=sum(r.attempts > 1 for r in results),
            cycle_increment=dn, rate_change=rate_change, increment_cuts=cuts,
        )
        history.append(rec)
        profile.to_csv(out_dir / "wear.csv.tmp", index=False, float_format="%.9g")
        (out_dir / "wear.csv.tmp").replace(out_dir / "wear.csv")
        pd.DataFrame([asdict(h) for h in history]).to_csv(out_dir / "history.csv.tmp",
                                                           index=False, float_format="%.6g")
        (out_dir / "history.csv.tmp").replace(out_dir / "history.csv")
        _save_state(out_dir / "state.npz", cycle=cycle, raw=np.vstack(raw), node_ids=ids,
                    mesh_node_ids=pinion.node_ids, coordinates=pinion.coordinates,
                    history=json.dumps([asdict(h) for h in history]),
                    vtu_files=json.dumps(vtu_files), ccx_runs=ccx_runs,
                    hint_g=hint[0], hint_angle=hint[1], rate_first=rate_first)
        if not opts.keep_work:
            shutil.rmtree(out_dir / "work", ignore_errors=True)
        if progress:
            progress(f"{label} done: dN = {dn:,}, {rec.cycles_done:,} load cycles, max wear "
                     f"{rec.max_wear_mm * 1e3:.2f} um, error vs VDI {err * 100:.1f} %, "
                     f"min scaled Jacobian {quality:.3f}, roughness {osc:.1f}, "
                     f"{rec.wall_s:.1f} s")
        check_stability(case, history, out_dir)
    summary = RunSummary(
        case=case.name, version=__version__,
        cycle_increment=fixed_dn if adaptive is None else "auto", cycles=total,
        n_cycles=len(history), rigid_master=scene.rigid_master,
        runtime_s=time.perf_counter() - t_start, ccx_runs=ccx_runs, counts=pm.counts(),
        settings={"positions": len(positions), "mesh": asdict(case.mesh),
                  "wear": asdict(case.wear), "jobs": opts.jobs, "threads": opts.threads,
                  "ccx": str(ccx.path), "ccx_version": ccx.version,
                  "adaptive": asdict(adaptive) if adaptive else None,
                  "cycle_increments": [h.cycle_increment for h in history]},
        error_vs_vdi={"relative_l2_band": history[-1].error_vs_vdi,
                      "band": "A..E without the outer 10 % at each end and +-5 % around C"},
        notes=notes,
    )
    _atomic_write(out_dir / "summary.json", json.dumps(asdict(summary), indent=2))
    return summary


def check_stability(case: Case, history: list[CycleRecord], out_dir: Path) -> None:
    """Stop a run whose worn mesh or wear field is degrading, after its cycle was saved.

    Limits from [wear]: the lowest scaled Jacobian of the worn mesh, and the roughness of
    the applied wear (second-difference energy relative to VDI's) when it also grew over
    the last two updates.
    """
    rec = history[-1]
    where = (f"after cycle {rec.cycle} ({rec.cycles_done:,} load cycles; results up to "
             f"it are in {out_dir})")
    if rec.min_scaled_jacobian < case.wear.min_element_quality:
        raise MeshError(
            f"the worn mesh degraded {where}: minimum scaled Jacobian "
            f"{rec.min_scaled_jacobian:.3f} < wear.min_element_quality = "
            f"{case.wear.min_element_quality:g}; use a smaller cycle increment, more "
            "smoothing passes (or smoothing = \"binomial\") or a coarser contact mesh")
    rough = [h.oscillation_ratio for h in history[-3:]]
    if (len(rough) == 3 and rough[-1] > case.wear.max_roughness
            and rough[0] < rough[1] < rough[2]):
        raise MeshError(
            f"the wear field grows rough {where}: roughness {rough[-1]:.1f} > "
            f"wear.max_roughness = {case.wear.max_roughness:g} and rising over the last "
            "updates (seed Fig. 11); use a smaller cycle increment, more smoothing passes "
            "or smoothing = \"binomial\"")


def oscillation_ratios(profile: pd.DataFrame, chain: int) -> tuple[float, float]:
    """Roughness of the applied and the unsmoothed wear along the reference flank, as the
    energy of the second difference in the band relative to the VDI 2736 profile's."""
    p = profile[profile["chain"] == chain].sort_values("arc_length_mm")
    mask = p["in_band"].to_numpy()
    ref = oscillation_energy(np.nan_to_num(p["vdi_wear_mm"].to_numpy()), mask)
    if ref <= 0.0:
        return float("nan"), float("nan")
    return (oscillation_energy(p["wear_mm"].to_numpy(), mask) / ref,
            oscillation_energy(p["wear_raw_mm"].to_numpy(), mask) / ref)


def wear_profile(scene: _Scene, geo: PairGeometry, chains: list[SurfaceChain],
                 smoothed: list[np.ndarray], raw: list[np.ndarray], vdi: VdiResult,
                 fraction_of_cycles: float) -> pd.DataFrame:
    """Final wear per slave node with the VDI 2736 wear at the same point."""
    frames = []
    for tooth, (chain, sm, rw) in enumerate(zip(chains, smoothed, raw, strict=True)):
        xy, g, r, on_involute = _original_flank(scene, geo, chain)
        vdi_w = vdi.wear_at_g(g) * fraction_of_cycles
        vdi_w = np.where(on_involute, vdi_w, np.nan)
        frames.append(pd.DataFrame({
            "node": chain.node_ids, "chain": tooth, "x_mm": xy[:, 0], "y_mm": xy[:, 1],
            "radius_mm": r, "arc_length_mm": chain.arc_length(xy), "g_mm": g,
            "wear_mm": np.linalg.norm(sm, axis=1), "wear_raw_mm": np.linalg.norm(rw, axis=1),
            "wear_x_mm": sm[:, 0], "wear_y_mm": sm[:, 1],
            "vdi_wear_mm": vdi_w,
            "in_band": on_involute & vdi_band_mask(geo, g),
        }))
    return pd.concat(frames, ignore_index=True)


__all__ = ["AdaptiveIncrement", "RunOptions", "RunSummary", "build_scene", "check_stability",
           "friction_load_factor", "pass_fields", "pass_positions", "profile_errors",
           "run_wear", "solve_pass", "wear_profile"]
