"""The contact pass: the mesh positions of one pass solved by ccx, reduced to fields.

Each position is an independent small-strain contact problem: both meshes are turned
rigidly in Python to the position's roll angle and CalculiX solves the contact there (2D
plane strain; the pinion's rim and sector sides turn with a rotation dof through linear
MPCs, which works in 2D where ``*RIGID BODY`` does not). Positions run in parallel ccx
processes. :func:`pass_fields` turns the solutions into what the Archard integral of
wear.py needs: each slave node's pressure and its place on the master at every position
(the sliding comes from the positions themselves).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Sequence
from concurrent.futures import Executor, ThreadPoolExecutor, as_completed
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from .deck import (
    PositionDeck,
    render_gear_meshes,
    render_position_deck,
    slab_for,
    through_thickness,
)
from .positions import Position, initial_angle_guess, torque_per_width
from .progress import Reporter
from .results import read_dat_nodes, read_frd
from .scene import ContactModel, Scene, chain_xy, rotate_about
from .solver import CcxInfo, SolverDivergence, SolverTimeout, run_ccx
from .wear import PassField, SurfaceChain, nearest_segment, outward_normals, project_on_polyline


@dataclass(frozen=True)
class PassSettings:
    """How the positions of a pass are run (not part of the case: same results)."""

    jobs: int = 2  # ccx processes in parallel (positions are independent)
    threads: int = 1  # threads per ccx process
    keep_work: bool = False  # keep every position's deck and results
    retry_divergence: bool = True
    timeout_s: float | None = None  # wall-time limit of one ccx run (None: none)
    # where the positions run: None, a pool of ``jobs`` threads here; else an Executor of a
    # Dask cluster (Client.get_executor(), `gearwear run --scheduler`), a task per position
    executor: Executor | None = None


class ContactState(Protocol):
    """The contact solution at one roll angle of a pass, as the pass fields read it: a
    solved position, or an increment of a rotating pass. Displacements are in the fixed
    frame, where the pinion has turned by ``roll_rad`` about its centre."""

    @property
    def roll_rad(self) -> float: ...

    pressure: dict[int, float]  # CPRESS at pinion contact nodes in contact
    slave_displacement: dict[int, tuple[float, float]]
    master_displacement: dict[int, tuple[float, float]]  # empty for a rigid gear


@dataclass(frozen=True)
class PositionResult:
    """Contact solution of one position, reduced to what the wear needs."""

    position: Position
    angle_rad: float  # rotation of the pinion under the torque: closing + elastic
    closing_rad: float  # the rigid part: the gap the wear has opened, turned through
    pressure: dict[int, float]  # CPRESS at pinion contact nodes
    slave_displacement: dict[int, tuple[float, float]]
    master_displacement: dict[int, tuple[float, float]]
    iterations: int
    wall_s: float
    attempts: int  # ccx runs this position took (more than 1: diverged and retried)

    @property
    def roll_rad(self) -> float:
        return self.position.roll_rad


# The contact step closes the gap with a prescribed angle; too small an angle leaves it
# open and the load step singular, too large only costs iterations. On divergence the
# position is retried with a larger angle, then also smaller increments: (angle factor,
# increment) where the factor scales the elastic part of the start angle. The second rung
# keeps whole increments: in the seed's default-mesh life run (worn to 0.22 mm, with the
# start at the bare previous angle, a speed lever since reverted) a start short of contact
# diverged on every old rung, and 1.5x the angle converged with one increment, not halves.
RETRY_LADDER = ((1.0, 1.0), (1.5, 1.0), (1.5, 0.5), (2.5, 0.25))
START_ANGLE_MARGIN = 1.2  # start the contact step a little past the expected elastic angle
# a point this far behind a rigid flank is not facing it (the chords of the convex flanks
# keep the unworn pair's gaps at or above 0; 3 teeth each gave -0.108 rad without it)
BEHIND_TOLERANCE_MM = 1.0e-3


@dataclass(frozen=True)
class Flanks:
    """Both bodies' contact chains in their body frames (roll 0) with outward normals:
    what the rigid gap between the worn flanks is measured on."""

    pinion: list[tuple[np.ndarray, np.ndarray]]  # (coordinates, normals) per chain
    gear: list[tuple[np.ndarray, np.ndarray]]

    @classmethod
    def of(cls, model: ContactModel) -> Flanks:
        def chains(mesh, chs):
            out = []
            for ch in chs:
                xy = chain_xy(mesh, ch)
                out.append((xy, outward_normals(mesh, ch, xy)))
            return out

        return cls(chains(model.pinion, model.slave_chains),
                   chains(model.gear, model.master_chains))


def _turn_closing(moving: bool, points: np.ndarray, surface: np.ndarray,
                  normals: np.ndarray, center: np.ndarray) -> float:
    """Smallest pinion rotation (rad) that closes the gap between ``points`` and
    ``surface`` (outward ``normals``), measured along the surface normal at the nearest
    point; points whose nearest point is a surface end are left to the other direction,
    and points behind the surface (more than BEHIND_TOLERANCE_MM: the rigid flanks never
    overlap) belong to a tooth that faces another one (sectors of several teeth).
    ``moving``: the points turn with the pinion (else the surface does)."""
    k, t, _ = nearest_segment(points, surface)
    interior = ((k > 0) | (t > 0.0)) & ((k < len(surface) - 2) | (t < 1.0))
    n = (1.0 - t)[:, None] * normals[k] + t[:, None] * normals[k + 1]
    n /= np.linalg.norm(n, axis=1)[:, None]
    q = surface[k] + t[:, None] * (surface[k + 1] - surface[k])
    gap = np.einsum("ij,ij->i", points - q, n)
    arm = (points if moving else q) - center
    velocity = np.column_stack([-arm[:, 1], arm[:, 0]])  # per rad of pinion rotation
    rate = np.einsum("ij,ij->i", velocity, n) * (-1.0 if moving else 1.0)
    ok = interior & (rate > 0.1 * np.linalg.norm(arm, axis=1)) & (gap > -BEHIND_TOLERANCE_MM)
    return float(np.min(gap[ok] / rate[ok])) if np.any(ok) else math.inf


def closing_angle(scene: Scene, flanks: Flanks, roll_rad: float) -> float:
    """Rotation of the pinion past ``roll_rad`` at which its flank first touches the
    gear's, both rigid: the gap the wear of both flanks has opened (about 0 unworn;
    wear / r_b1 where the flanks are worn). Checked both ways (pinion nodes against the
    gear surface and gear nodes against the pinion's), so corner contact is found too."""
    geo = scene.geo
    gear_turn = -roll_rad * geo.pinion.teeth / geo.gear.teeth
    c1 = np.asarray(scene.pinion_center)
    best = math.inf
    for pxy, pn in flanks.pinion:
        p = rotate_about(pxy, roll_rad, scene.pinion_center)
        p_n = rotate_about(pn, roll_rad, (0.0, 0.0))
        for gxy, gn in flanks.gear:
            g = rotate_about(gxy, gear_turn, scene.gear_center)
            g_n = rotate_about(gn, gear_turn, (0.0, 0.0))
            best = min(best, _turn_closing(True, p, g, g_n, c1),
                       _turn_closing(False, g, p, p_n, c1))
    return best if math.isfinite(best) else 0.0


def _write_mesh_deck(scene: Scene, model: ContactModel, pos: Position, work: Path
                     ) -> list[tuple[int, float, float]]:
    """Place both meshes at the position's roll, write mesh.inp; return the driven nodes
    (rim and sides of the pinion, every slab layer) with their offsets from the centre."""
    case, geo = scene.case, scene.geo
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    pinion, gear = model.pinion, model.gear
    p_xy = rotate_about(pinion.coordinates, pos.roll_rad, pinion.center)
    g_xy = rotate_about(gear.coordinates, -pos.roll_rad * z1 / z2, gear.center)
    placed = [replace(pinion, coordinates=p_xy), replace(gear, coordinates=g_xy)]
    thickness = case.mesh.slab_thickness_mm
    slab = slab_for(placed, thickness) if thickness > 0 else None
    (work / "mesh.inp").write_text(render_gear_meshes(placed, case.name, pos.roll_rad,
                                                      slab=slab))
    driven = np.unique(np.concatenate([pinion.node_sets["RIM"], pinion.node_sets["SIDES"]]))
    source = driven
    if slab is not None:  # every layer of the rim turns with the angle
        driven, source = through_thickness(pinion, driven, slab)
    d_xy = p_xy[np.searchsorted(pinion.node_ids, source)] - np.asarray(pinion.center)
    return [(int(n), float(x), float(y)) for n, (x, y) in zip(driven, d_xy, strict=True)]


def _run_with_retries(scene: Scene, model: ContactModel, pos: Position,
                      driven: list[tuple[int, float, float]], work: Path, ccx: CcxInfo,
                      closing: float, elastic: float, settings: PassSettings,
                      report: Reporter):
    """Render and run the position deck, walking down the retry ladder on divergence;
    (ccx run, attempts used). The start angle is the rigid ``closing`` angle plus the
    expected ``elastic`` one, the latter scaled up on each retry."""
    case = scene.case
    ladder = RETRY_LADDER if settings.retry_divergence else RETRY_LADDER[:1]
    for attempt, (angle_factor, increment) in enumerate(ladder):
        spec = PositionDeck(
            case_name=case.name, position=pos.index, roll_rad=pos.roll_rad, g_mm=pos.g_mm,
            mesh_file="mesh.inp", rotation_node=model.rotation_node,
            pinion_center=model.pinion.center, driven_nodes=driven,
            pinion_material=case.pinion_material, gear_material=case.gear_material,
            rigid_master=scene.rigid_master,
            torque_Nmm_per_mm=torque_per_width(case, scene.geo, pos.g_mm),
            initial_angle_rad=closing + elastic * angle_factor,
            contact_stiffness_N_per_mm3=case.wear.contact_stiffness_N_per_mm3,
            contact_change_fraction=case.wear.contact_change_fraction,
            increment=increment, slab_thickness_mm=case.mesh.slab_thickness_mm,
        )
        (work / "pos.inp").write_text(render_position_deck(spec))
        try:
            run, runs = _run_timed(ccx, work / "pos.inp", settings, pos, report)
            return run, attempt + runs
        except SolverDivergence:
            if attempt == len(ladder) - 1:
                raise
            report.note(f"  position {pos.index}: diverged, retrying with increments of "
                        f"{ladder[attempt + 1][1]:g} and a larger start angle")
    raise AssertionError("unreachable: the ladder has at least one rung")


def _run_timed(ccx: CcxInfo, deck: Path, settings: PassSettings, pos: Position,
               report: Reporter):
    """(the ccx run, ccx runs it took): a run that times out is tried once more (a
    stalled process is not a diverged one); a second timeout fails the run with the
    deck's path (SolverTimeout); a divergence goes to the retry ladder."""
    step = f"contact position {pos.index} (g = {pos.g_mm:.3f} mm)"
    try:
        return run_ccx(ccx, deck, threads=settings.threads, step_name=step,
                       timeout_s=settings.timeout_s, stop_when_contact_lost=True), 1
    except SolverTimeout:
        report.note(f"  position {pos.index}: ccx took longer than {settings.timeout_s:g} s, "
                    "running it once more")
    return run_ccx(ccx, deck, threads=settings.threads, step_name=step,
                   timeout_s=settings.timeout_s, stop_when_contact_lost=True), 2


def solve_position(scene: Scene, model: ContactModel, pos: Position, work: Path,
                   ccx: CcxInfo, closing: float, elastic: float, settings: PassSettings,
                   report: Reporter) -> PositionResult:
    """Solve one position with ccx and read its pressure, displacements and angle; the
    contact step starts from the rigid ``closing`` angle plus an ``elastic`` guess."""
    work.mkdir(parents=True, exist_ok=True)
    driven = _write_mesh_deck(scene, model, pos, work)
    run, attempts = _run_with_retries(scene, model, pos, driven, work, ccx, closing, elastic,
                                      settings, report)
    contact = read_frd(run.frd_path, names=["CONTACT"])[-1]
    disp = [b for b in read_frd(run.frd_path, names=["DISP"]) if b.step == contact.step][-1]
    cp = contact.column("CPRESS")
    uvals = {int(n): (float(u[0]), float(u[1])) for n, u in zip(disp.node_ids, disp.values,
                                                                  strict=True)}
    slave_ids = set(int(n) for n in model.pinion.node_sets["CONTACT"])
    pressure = {int(n): float(v) for n, v in zip(contact.node_ids, cp, strict=True)
                if v > 0 and int(n) in slave_ids}
    slave_u = {n: uvals.get(n, (0.0, 0.0)) for n in slave_ids}
    master_u = {} if scene.rigid_master else {
        int(n): uvals.get(int(n), (0.0, 0.0)) for n in model.gear.node_sets["CONTACT"]}
    rot = [b for b in read_dat_nodes(run.dat_path, "PINION_ROTATION")
           if b.quantity.startswith("displacement")]
    angle = float(rot[-1].values[0, 0])
    if not settings.keep_work:
        shutil.rmtree(work, ignore_errors=True)
    return PositionResult(pos, angle, closing, pressure, slave_u, master_u, run.n_iterations,
                          run.wall_s, attempts)


def _position_line(label: str, r: PositionResult, n_positions: int) -> str:
    return (f"  {label} position {r.position.index + 1}/{n_positions} g = "
            f"{r.position.g_mm:7.3f} mm: {r.iterations} iterations, {r.wall_s:.1f} s, p_max "
            f"{max(r.pressure.values(), default=0):.1f} MPa, angle {r.angle_rad * 1e3:.3f} mrad")


def solve_pass(scene: Scene, model: ContactModel, positions: list[Position], work: Path,
               ccx: CcxInfo, settings: PassSettings, report: Reporter | None = None,
               label: str = "pass",
               angle_hint: tuple[np.ndarray, np.ndarray] | None = None
               ) -> list[PositionResult]:
    """Solve every position: ``jobs`` at a time here, or each as a task of
    ``settings.executor`` (a Dask cluster).

    The contact step starts from the rigid closing angle of the worn flanks at the
    position plus the elastic angle of ``angle_hint`` (g, elastic angle) of the previous
    cycle at the same g or, in the first cycle, a stiffness estimate, with a margin. A
    start never depends on other positions of the same pass, so the results do not
    depend on how many run at once (chaining each batch to the one before changed the
    largest wear by up to 0.37 % between --jobs 1 and 2).
    """
    report = report or Reporter()
    report.pass_started(label, len(positions))
    estimate = initial_angle_guess(scene.case, scene.geo)
    flanks = Flanks.of(model)
    solved: dict[int, PositionResult] = {}
    remote = settings.executor is not None
    # a task on a cluster worker gets plain settings and a silent reporter (its retries
    # still show in the history's counts)
    task_settings, task_report = ((replace(settings, executor=None), Reporter()) if remote
                                  else (settings, report))
    with (nullcontext(settings.executor) if remote
          else ThreadPoolExecutor(max_workers=max(1, settings.jobs))) as pool:
        futures = []
        for p in positions:
            elastic = float(np.interp(p.g_mm, *angle_hint)) if angle_hint else estimate
            futures.append(pool.submit(solve_position, scene, model, p,
                                       work / f"pos_{p.index:03d}", ccx,
                                       closing_angle(scene, flanks, p.roll_rad),
                                       START_ANGLE_MARGIN * elastic, task_settings,
                                       task_report))
        try:
            for fut in as_completed(futures):
                r = fut.result()
                solved[r.position.index] = r
                report.position_done(_position_line(label, r, len(positions)))
        except BaseException:
            for fut in futures:  # no new ccx after a failure
                fut.cancel()
            raise
    return [solved[p.index] for p in positions]


def largest_elastic_angle(results: list[PositionResult]) -> float:
    """The pass's largest elastic pinion rotation (rad): the solved angle less the rigid
    closing angle the wear needs (times r_b1: the tooth deflection)."""
    return max(r.angle_rad - r.closing_rad for r in results)


def angle_hint(results: list[PositionResult]) -> tuple[np.ndarray, np.ndarray]:
    """(g, elastic angle) of a solved pass: where the next pass starts its contact steps,
    on top of the closing angle its own worn flanks need."""
    return (np.array([r.position.g_mm for r in results]),
            np.array([r.angle_rad - r.closing_rad for r in results]))


def _chains_at_rest(mesh, chains: list[SurfaceChain]
                    ) -> list[tuple[SurfaceChain, np.ndarray, np.ndarray]]:
    """(chain, body-frame coordinates, arc length) of each chain: what the other body's
    nodes are projected onto."""
    out = []
    for chain in chains:
        xy = chain_xy(mesh, chain)
        out.append((chain, xy, chain.arc_length(xy)))
    return out


def pass_fields(scene: Scene, model: ContactModel, results: Sequence[ContactState],
                chains: list[SurfaceChain] | None = None) -> list[PassField]:
    """Pressure and master coordinate of the nodes of each slave chain (default: all) at
    every position (or increment)."""
    geo = scene.geo
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    pinion, gear = model.pinion, model.gear
    masters = _chains_at_rest(gear, model.master_chains)
    fields = []
    for chain in model.slave_chains if chains is None else chains:
        xy_body = chain_xy(pinion, chain)
        s = chain.arc_length(xy_body)
        n_pos, n = len(results), len(chain.node_ids)
        pressure = np.zeros((n_pos, n))
        xi = np.zeros((n_pos, n))
        for k, r in enumerate(results):
            u = np.array([r.slave_displacement.get(int(i), (0.0, 0.0)) for i in chain.node_ids])
            placed = rotate_about(xy_body, r.roll_rad, pinion.center) + u
            # into the gear's body frame (roll 0 placement)
            in_gear = rotate_about(placed, r.roll_rad * z1 / z2, gear.center)
            best = np.full(n, np.inf)
            for ci, (mc, xy0, arc0) in enumerate(masters):
                if scene.rigid_master:
                    poly = xy0
                else:
                    ug = np.array([r.master_displacement.get(int(i), (0.0, 0.0))
                                   for i in mc.node_ids])
                    poly = xy0 + rotate_about(ug, r.roll_rad * z1 / z2, (0.0, 0.0))
                xi_c, dist = project_on_polyline(in_gear, poly, arc0)
                better = dist < best
                best = np.where(better, dist, best)
                # separate master teeth: offset coordinates so jumps never count as slides
                xi[k] = np.where(better, xi_c + 1.0e4 * ci, xi[k])
            pressure[k] = [r.pressure.get(int(i), 0.0) for i in chain.node_ids]
        fields.append(PassField(s_mm=s, roll_rad=np.array([r.roll_rad for r in results]),
                                pressure=pressure, master_coordinate=xi))
    return fields


def gear_pass_fields(scene: Scene, model: ContactModel, results: Sequence[ContactState],
                     chains: list[SurfaceChain] | None = None) -> list[PassField]:
    """The gear flank's pressure and its slide against the pinion at every position, for
    the gear's own Archard wear (two-body wear).

    Each gear flank node, deformed and carried into the pinion's body frame, is projected
    onto the deformed pinion flank: that point's arc coordinate changes from position to
    position by the node's slide, and the pinion's contact pressure there (interpolated
    between its nodes) is the pressure on the gear node; a node farther from the pinion
    flank than a quarter of a contact element is not in contact. The pressure of one
    contact definition projected across, rather than a second contact pair with the
    roles swapped (which would double the contact stiffness): benchmarks/two_body.md
    compares the two at three positions.
    """
    geo = scene.geo
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    pinion, gear = model.pinion, model.gear
    reach = 0.25 * scene.case.mesh.contact_size_mm
    slaves = _chains_at_rest(pinion, model.slave_chains)
    fields = []
    for chain in model.master_chains if chains is None else chains:
        xy_body = chain_xy(gear, chain)
        n_pos, n = len(results), len(chain.node_ids)
        pressure = np.zeros((n_pos, n))
        xi = np.zeros((n_pos, n))
        for k, r in enumerate(results):
            roll, turn = r.roll_rad, -r.roll_rad * z1 / z2
            ug = np.array([r.master_displacement.get(int(i), (0.0, 0.0))
                           for i in chain.node_ids])
            placed = rotate_about(xy_body, turn, gear.center) + ug
            in_pinion = rotate_about(placed, -roll, pinion.center)
            best = np.full(n, np.inf)
            for ci, (sc, xy0, arc0) in enumerate(slaves):
                up = np.array([r.slave_displacement.get(int(i), (0.0, 0.0))
                               for i in sc.node_ids])
                poly = xy0 + rotate_about(up, -roll, (0.0, 0.0))
                xi_c, dist = project_on_polyline(in_pinion, poly, arc0)
                p_nodes = np.array([r.pressure.get(int(i), 0.0) for i in sc.node_ids])
                better = dist < best
                best = np.where(better, dist, best)
                xi[k] = np.where(better, xi_c + 1.0e4 * ci, xi[k])
                pressure[k] = np.where(better, np.interp(xi_c, arc0, p_nodes), pressure[k])
            pressure[k] = np.where(best <= reach, pressure[k], 0.0)
        fields.append(PassField(s_mm=chain.arc_length(xy_body),
                                roll_rad=np.array([r.roll_rad for r in results]),
                                pressure=pressure, master_coordinate=xi))
    return fields
