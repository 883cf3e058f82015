"""The sections across the face coupled by each elastic tooth's 3D stiffness.

The sections of engines/face.py and helical.py are plane-strain slices that share only
the pinion's rotation; a real tooth also carries load across the face by shear and
plate bending, and its face ends are free. Both are linear elasticity of the tooth
body, while what is nonlinear (the contact) is local to each section. So the coupling
is a linear correction on top of the sections: for each elastic body, ccx assembles the
stiffness of its plane mesh stacked across the face (every plane turned by the helix,
rim and sector sides held; ccx/face_deck.py, a matrix-storage run), scipy condenses it
onto a grid on the loaded flank (``PROFILE_POINTS`` radii on every node plane, each a
hat-shaped pressure along the profile), and the same grid is condensed from the plane
model (the body's 2D stiffness). Their difference

    D = C_3D - C_sections,  C_sections[(k, i), (l, j)] = delta_ij c_2D[k, l] / w_j

(w_j the plane's share of the face) is what the tooth's third dimension adds: zero for
a load even across an endless straight face, the free ends' softening at the ends, the
neighbours' help under a load peak, and, on a helical tooth whose load line climbs the
profile across the face, the coupling of the root-loaded sections to the tip-loaded
ones. A section's load then sees the sections' own curve at its rotation less the
extra approach D puts there (both bodies' summed, over r_b1), solved by Newton with the
torque balance (:func:`coupled_torques`).

The grid loads are transverse loads of 1 N along the flank's inward normal; on a
helical flank the contact force leans by beta_b out of the transverse plane, so each
grid load also carries its axial part (tan beta_b per N) and the approach is measured
along the same 3D direction (per unit transverse approach). Teeth are coupled within a
tooth pair only: the rim is held, and a neighbouring tooth's load reaches another
tooth's flank only through the rim.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

import numpy as np
import scipy.sparse.linalg as spla

from ..ccx.face_deck import Stack, render_face_stiffness_deck, stack_for
from ..ccx.results import read_matrix_storage
from ..ccx.solver import CcxInfo, run_ccx
from ..ccx.stiffness import export_stiffness
from ..common.errors import ContactSolveError, SolverError
from ..inputs.case import Case
from ..model.mesh import GearMesh
from ..wear.archard import SurfaceChain, outward_normals
from ..wear.scene import ContactModel, Scene, build_scene, chain_xy, rotate_about
from .flank_faces import chain_faces, shape_weights

# radii of the flank grid along the loaded profile (each a hat of the grid spacing)
PROFILE_POINTS = 16
# the coupling's flank elements, in normal modules (D within 1 % of 0.04 module's)
COUPLING_SIZE_MODULES = 0.08
# hats across the face, in normal modules, and element layers per hat
HAT_SPACING_MODULES = 0.4
LAYERS_PER_HAT = 2
# Newton on the coupled sections: the torque residual's share of the mean torque
COUPLED_TOLERANCE = 1.0e-10
MAX_NEWTON_STEPS = 60
# with neighbouring teeth: rounds of the teeth's shares, and when the torques hold still
MAX_SHARE_ROUNDS = 30
SHARE_TOLERANCE = 1.0e-9


@dataclass(frozen=True)
class BodyCoupling:
    """One elastic body's extra compliance on its flank grid: the approach (mm, along
    the load) at each grid load per N of each, plane-major (row j * m + k: plane j,
    radius k)."""

    role: str
    radius_mm: np.ndarray  # (m,) the grid's radii from the body's centre
    z_mm: np.ndarray  # (p,) node planes
    extra_mm_per_N: np.ndarray  # (p m, p m)

    def spread(self, z_mm: np.ndarray, radius_mm: np.ndarray) -> np.ndarray:
        """(n, p m): each point's bilinear share of the grid loads (rows sum to 1);
        points outside the grid take its edge."""
        pz = _hat_shares(self.z_mm, z_mm)
        pr = _hat_shares(self.radius_mm, radius_mm)
        return (pz[:, :, None] * pr[:, None, :]).reshape(len(z_mm), -1)


def _hat_shares(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(n, len(nodes)) linear interpolation weights of points ``x`` on ``nodes``."""
    x = np.clip(np.asarray(x, dtype=float), nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    t = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    out = np.zeros((len(x), len(nodes)))
    rows = np.arange(len(x))
    out[rows, i] = 1.0 - t
    out[rows, i + 1] += t
    return out


@dataclass(frozen=True)
class FaceCoupling:
    """Both elastic bodies' extra compliance (a rigid gear has none), and what making
    it cost."""

    bodies: tuple[BodyCoupling, ...]
    layers: int
    wall_s: float

    def matrix(self, z_mm: np.ndarray, pinion_radius_mm: np.ndarray,
               gear_radius_mm: np.ndarray, width_mm: np.ndarray, tooth: np.ndarray,
               share: np.ndarray | None = None) -> np.ndarray:
        """(n, n) extra approach (mm) at contact c per N/mm of load at contact d (over
        its width). Per contact (rows) and tooth touching there (columns, or one
        column): the radii on each body, which tooth pair it is (teeth of different
        pairs do not couple) and its share of the contact's load (default: all)."""
        z = np.asarray(z_mm, dtype=float)
        r_p = np.atleast_2d(np.asarray(pinion_radius_mm, dtype=float).T).T
        r_g = np.atleast_2d(np.asarray(gear_radius_mm, dtype=float).T).T
        tooth = np.atleast_2d(np.asarray(tooth).T).T
        share = np.ones(r_p.shape) if share is None else np.atleast_2d(
            np.asarray(share, dtype=float).T).T
        n, q = r_p.shape
        sub_z = np.repeat(z, q)
        same = tooth.ravel()[:, None] == tooth.ravel()[None, :]
        gather = np.zeros((n, n * q))  # contact <- its teeth, by their shares
        gather[np.repeat(np.arange(n), q), np.arange(n * q)] = share.ravel()
        sub = np.zeros((n * q, n * q))
        for body in self.bodies:
            radius = r_p if body.role == "pinion" else r_g
            w = body.spread(sub_z, radius.ravel())
            sub += w @ body.extra_mm_per_N @ w.T
        return gather @ (sub * same) @ gather.T * np.asarray(width_mm)[None, :]


@dataclass(frozen=True)
class _Flank:
    """A body's loaded flank in its own frame: chain node ids, coordinates, outward
    normals and each node's share of the chain's length."""

    node_ids: np.ndarray
    xy: np.ndarray
    normals: np.ndarray
    length_mm: np.ndarray

    @classmethod
    def of(cls, mesh: GearMesh, chain: SurfaceChain) -> _Flank:
        xy = chain_xy(mesh, chain)
        return cls(np.asarray(chain.node_ids), xy, outward_normals(mesh, chain, xy),
                   shape_weights(xy, chain_faces(mesh, chain)))


def _grid_loads(flank: _Flank, center: np.ndarray, radius_mm: np.ndarray) -> np.ndarray:
    """(nodes, m): each grid load's share on the flank nodes (a hat in radius, 1 N)."""
    r = np.hypot(*(flank.xy - center).T)
    step = radius_mm[1] - radius_mm[0]
    hat = np.clip(1.0 - np.abs(r[:, None] - radius_mm[None, :]) / step, 0.0, None)
    hat *= flank.length_mm[:, None]
    total = hat.sum(axis=0)
    if np.any(total <= 0.0):
        raise SolverError(f"the face coupling's flank grid ({len(radius_mm)} radii, "
                          f"{step:.3g} mm apart) has a radius with no flank node near it: "
                          "the coupling's flank mesh is too coarse; set [mesh] "
                          "face_coupling = \"none\" or report the case")
    return hat / total


def _directions(flank: _Flank, center: np.ndarray, turn: float, turn_per_mm: float
                ) -> np.ndarray:
    """(nodes, 3) each flank node's grid-load direction on a plane turned by ``turn``:
    the inward transverse normal and the helix's axial lean (tan beta_b per N)."""
    c, s = math.cos(turn), math.sin(turn)
    n = -flank.normals @ np.array([[c, s], [-s, c]])
    rel = rotate_about(flank.xy, turn, tuple(center)) - center
    r = np.hypot(*rel.T)
    tangential = np.column_stack([-rel[:, 1], rel[:, 0]]) / r[:, None]
    axial = -turn_per_mm * r * np.einsum("ij,ij->i", n, tangential)
    return np.column_stack([n, axial])


def _stacked_compliance(scene: Scene, mesh: GearMesh, flank: _Flank, role: str,
                        radius_mm: np.ndarray, stack: Stack, work: Path, ccx: CcxInfo,
                        threads: int) -> np.ndarray:
    """(p m, p m) the 3D body's approach at each grid load per N of each (ccx's
    stiffness, condensed by solves of one factorisation)."""
    geo, case = scene.geo, scene.case
    center = np.asarray(mesh.center)
    sign = 1.0 if role == "pinion" else -1.0
    radius_ref = (geo.pinion if role == "pinion" else geo.gear).reference_radius_mm
    turn_per_mm = sign * math.tan(geo.helix_angle_rad) / radius_ref
    turns = turn_per_mm * stack.z_mm
    planes = [rotate_about(mesh.coordinates, t, mesh.center) for t in turns]
    material = case.pinion_material if role == "pinion" else case.gear_material
    work.mkdir(parents=True, exist_ok=True)
    deck = work / "face_stiffness.inp"
    deck.write_text(render_face_stiffness_deck(case.name, mesh, planes, stack, material))
    run_ccx(ccx, deck, threads=threads, step_name=f"3D stiffness of the {role}")
    stored = read_matrix_storage(deck.with_suffix(".sti"), deck.with_suffix(".dof"))
    lookup = {(int(n), int(d)): k for k, (n, d) in enumerate(zip(stored.nodes, stored.dofs,
                                                                strict=True))}
    shares = _grid_loads(flank, center, radius_mm)
    m = len(radius_mm)
    loads = np.zeros((stored.matrix.shape[0], len(stack.z_mm) * m))
    for j, turn in enumerate(turns):
        direction = _directions(flank, center, float(turn), turn_per_mm)
        for node, share, d in zip(flank.node_ids, shares, direction, strict=True):
            for dof in range(3):
                row = lookup.get((int(node) + j * stack.node_offset, dof + 1))
                if row is None:
                    raise SolverError(f"the {role}'s flank node {node} is held in its 3D "
                                      "stiffness: the flank reaches the rim or sides")
                loads[row, j * m:(j + 1) * m] = share * d[dof]
    return loads.T @ _factor(stored.matrix, role).solve(loads)


def _factor(matrix, role: str) -> spla.SuperLU:
    try:
        return spla.splu(matrix.tocsc(), permc_spec="MMD_ATA")
    except RuntimeError as err:
        raise SolverError(f"the {role}'s stiffness for the face coupling is singular "
                          f"({err}): check the mesh's rim and side sets") from None


def _plane_compliance(scene: Scene, mesh: GearMesh, flank: _Flank, role: str,
                      radius_mm: np.ndarray, work: Path, ccx: CcxInfo, threads: int
                      ) -> np.ndarray:
    """(m, m) the plane model's approach at each grid load per N/mm of each."""
    stiffness = export_stiffness(scene.case, mesh, role, None, work, ccx,
                                 "the face coupling's plane model", threads)
    rows = stiffness.rows_of(flank.node_ids, "the face coupling's plane model")
    shares = _grid_loads(flank, np.asarray(mesh.center), radius_mm)
    loads = np.zeros((stiffness.matrix.shape[0], len(radius_mm)))
    loads[rows] = (shares[:, None, :] * -flank.normals[:, :, None]).reshape(-1, len(radius_mm))
    return loads.T @ _factor(stiffness.matrix, role).solve(loads)


def profile_radii(scene: Scene, role: str, g_span_mm: tuple[float, float],
                  flank_radius_mm: np.ndarray) -> np.ndarray:
    """The grid's radii on ``role``'s flank over the pass's span of g, within the
    meshed flank (``flank_radius_mm``: its nodes')."""
    geo = scene.geo
    at = geo.pinion_radius_at if role == "pinion" else geo.gear_radius_at
    ends = np.sort(np.asarray(at(np.asarray(g_span_mm, dtype=float)), dtype=float))
    lo = max(ends[0], float(flank_radius_mm.min()))
    hi = min(ends[1], float(flank_radius_mm.max()))
    return np.linspace(lo, hi, PROFILE_POINTS)


def plane_widths(z_mm: np.ndarray) -> np.ndarray:
    """Each of evenly spaced planes' share of the face (the trapezoidal rule's weights)."""
    width = np.full(len(z_mm), z_mm[1] - z_mm[0])
    width[[0, -1]] *= 0.5
    return width


def _plane_shares(planes_mm: np.ndarray, nodes_mm: np.ndarray) -> np.ndarray:
    """(planes, nodes): each coarse hat's 1 N spread over the node planes by its shape
    and the planes' widths (the load), which also averages the planes' approach under
    it (the measure)."""
    share = _hat_shares(nodes_mm, planes_mm) * plane_widths(planes_mm)[:, None]
    return share / share.sum(axis=0)


def body_coupling(scene: Scene, mesh: GearMesh, chain: SurfaceChain, role: str,
                  g_span_mm: tuple[float, float], hats: int, layers_per_hat: int,
                  work: Path, ccx: CcxInfo, threads: int = 1) -> BodyCoupling:
    """One elastic body's extra compliance on its loaded flank (module docstring): on
    ``hats`` + 1 hats across the face, each over ``layers_per_hat`` element layers a
    side, so the element layers' own near field (a load on one node plane) stays out."""
    flank = _Flank.of(mesh, chain)
    radius = profile_radii(scene, role, g_span_mm,
                           np.hypot(*(flank.xy - np.asarray(mesh.center)).T))
    stack = stack_for([mesh], scene.case.face_width_mm, hats * layers_per_hat)
    c3 = _stacked_compliance(scene, mesh, flank, role, radius, stack, work / f"{role}_3d",
                             ccx, threads)
    c2 = _plane_compliance(scene, mesh, flank, role, radius, work / f"{role}_2d", ccx,
                           threads)
    extra = c3 - np.kron(np.diag(1.0 / plane_widths(stack.z_mm)), c2)
    nodes = np.linspace(stack.z_mm[0], stack.z_mm[-1], hats + 1)
    project = np.kron(_plane_shares(stack.z_mm, nodes), np.eye(len(radius)))
    extra = project.T @ extra @ project
    return BodyCoupling(role, radius, nodes, 0.5 * (extra + extra.T))


def coupling_hats(case: Case) -> int:
    """Hats across the face: one per ``HAT_SPACING_MODULES`` normal modules."""
    return max(2, round(case.face_width_mm / (HAT_SPACING_MODULES * case.pair.module_mm)))


def coupling_case(case: Case) -> Case:
    """The case meshed for the coupling: the 3D correction is the tooth body's, smooth
    along the flank, so its flank elements are ``COUPLING_SIZE_MODULES`` of the normal
    module (the case's, where finer is asked for nowhere), linear elements (the stacked
    deck's) and one tooth a gear (teeth do not couple: the rim is held), whatever the
    case's model holds."""
    size = max(case.mesh.contact_size_mm, COUPLING_SIZE_MODULES * case.pair.module_mm)
    return replace(case, mesh=replace(case.mesh, contact_size_mm=size, order=1,
                                      pinion_teeth=1, gear_teeth=1))


def coupling_for(case: Case, g_span_mm: tuple[float, float], work: Path, ccx: CcxInfo,
                 threads: int = 1, layers_per_hat: int = LAYERS_PER_HAT) -> FaceCoupling:
    """The case's coupling, on its own coarser mesh (:func:`coupling_case`)."""
    scene, pair, _ = build_scene(coupling_case(case))
    return face_coupling(scene, pair.model(scene), g_span_mm, coupling_hats(case),
                         layers_per_hat, work, ccx, threads)


def face_coupling(scene: Scene, model: ContactModel, g_span_mm: tuple[float, float],
                  hats: int, layers_per_hat: int, work: Path, ccx: CcxInfo,
                  threads: int = 1) -> FaceCoupling:
    """Each elastic body's coupling (the pinion's reference tooth; the gear's chain
    facing it), over the pass's span of g."""
    t0 = time.perf_counter()
    bodies = [body_coupling(scene, model.pinion, model.slave_chains[model.reference_chain],
                            "pinion", g_span_mm, hats, layers_per_hat, work, ccx, threads)]
    if not scene.rigid_master:
        bodies.append(body_coupling(scene, model.gear, model.master_chains[0], "gear",
                                    g_span_mm, hats, layers_per_hat, work, ccx, threads))
    return FaceCoupling(tuple(bodies), hats * layers_per_hat, time.perf_counter() - t0)


class Curve(Protocol):
    """A section's torque per mm against its rotation (engines/face.TorqueCurve)."""

    angle_rad: np.ndarray

    def torque_at(self, angle_rad: np.ndarray) -> np.ndarray: ...

    def slope_at(self, angle_rad: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SectionTerms:
    """The sections' terms at one position: per term its contact, curve, blend weight,
    rotation offset, and the pinion torque per curve torque (its width over the
    friction factor); a contact's torque per mm is its terms' blended curve torques."""

    contact: np.ndarray
    curve: np.ndarray
    blend: np.ndarray
    offset_rad: np.ndarray
    pinion_share_mm: np.ndarray

    def contact_shares(self, n: int) -> np.ndarray:
        """Each contact's pinion torque per torque per mm (both its terms agree)."""
        out = np.zeros(n)
        out[self.contact] = self.pinion_share_mm
        return out


@dataclass(frozen=True)
class CoupledSolution:
    """The coupled sections at one position: the common rotation, each contact's torque
    per mm, each term's rotation on its curve, Newton's steps."""

    angle_rad: float
    torque_Nmm_per_mm: np.ndarray
    term_angle_rad: np.ndarray
    steps: int


def term_values(curves, terms: SectionTerms, angles: np.ndarray, slope: bool = False
                ) -> np.ndarray:
    """Each term's curve torque per mm (``slope``: its derivative in the rotation) at
    the terms' rotations ``angles``."""
    out = np.zeros(len(angles))
    for j in np.unique(terms.curve[terms.blend > 0.0]):
        on = terms.curve == j
        out[on] = (curves[j].slope_at if slope else curves[j].torque_at)(angles[on])
    return out


def _evaluate(curves, terms: SectionTerms, angles: np.ndarray, n: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """(each contact's blended torque, its slope) at the terms' rotations."""
    return tuple(np.bincount(terms.contact, terms.blend * term_values(curves, terms, angles, d),
                             minlength=n) for d in (False, True))


def coupled_torques(curves, terms: SectionTerms, coupling: Callable[[np.ndarray], np.ndarray],
                    pinion_torque_Nmm: float, base_radius_mm: float, start_angle_rad: float,
                    start_torque: np.ndarray, where: str) -> CoupledSolution:
    """The coupled sections from their uncoupled solution. ``coupling`` gives the matrix
    (FaceCoupling.matrix) at the contacts' torques per mm: with neighbouring teeth in the
    model a tooth's share of a contact moves with its load, and Newton runs again on the
    matrix at its solution until the torques hold still (one round more otherwise)."""
    theta, tau = start_angle_rad, np.asarray(start_torque, dtype=float)
    scale = pinion_torque_Nmm / max(float(terms.contact_shares(len(tau)).sum()), 1e-300)
    for _ in range(MAX_SHARE_ROUNDS):
        sol = _newton(curves, terms, coupling(tau), pinion_torque_Nmm, base_radius_mm,
                      theta, tau, where)
        moved = float(np.max(np.abs(sol.torque_Nmm_per_mm - tau)))
        theta, tau = sol.angle_rad, sol.torque_Nmm_per_mm
        if moved <= SHARE_TOLERANCE * scale:
            return sol
    raise ContactSolveError(f"{where}: the teeth's shares of the coupled sections did not "
                            f"settle in {MAX_SHARE_ROUNDS} rounds (last change "
                            f"{moved / scale:.2e} of the mean torque); set [mesh] "
                            "face_coupling = \"none\" to use uncoupled sections")


def coupling_at(coupling: FaceCoupling, curves, terms: SectionTerms, z_mm: np.ndarray,
                width_mm: np.ndarray, g_mm: np.ndarray, pair: np.ndarray, geo
                ) -> Callable[[np.ndarray], np.ndarray]:
    """The contacts' coupling matrix as a function of their torques per mm: fixed (made
    once) when every curve is one tooth pair's, else spread over each contact's teeth by
    the curves' shares at those torques (contact_teeth)."""
    def at(torque: np.ndarray) -> np.ndarray:
        share, tooth, g = contact_teeth(curves, terms, torque, g_mm, pair,
                                        geo.pinion.base_pitch_mm)
        return coupling.matrix(z_mm, geo.pinion_radius_at(g), geo.gear_radius_at(g),
                               width_mm, tooth, share)

    if all(curves[j].tooth_share is None for j in np.unique(terms.curve)):
        fixed = at(np.zeros(len(g_mm)))
        return lambda torque: fixed
    return at


def _newton(curves, terms: SectionTerms, coupling_mm_per_N_per_mm: np.ndarray,
            pinion_torque_Nmm: float, base_radius_mm: float, start_angle_rad: float,
            start_torque: np.ndarray, where: str) -> CoupledSolution:
    """Newton on the contacts' torques per mm tau and the common rotation theta:
    tau_c = sum_t b_t T_t(theta + o_t - (M tau / r_b1)_c / r_b1), sum_c s_c tau_c = T."""
    n = len(start_torque)
    share = terms.contact_shares(n)
    width = max(float(share.sum()), 1e-300)
    scale = pinion_torque_Nmm / width  # the mean torque per mm: every row's unit
    m_rad = coupling_mm_per_N_per_mm / base_radius_mm ** 2  # rad per (N mm per mm)
    theta, tau = float(start_angle_rad), np.asarray(start_torque, dtype=float).copy()

    def residual(theta: float, tau: np.ndarray):
        lag = (m_rad @ tau)[terms.contact]
        got, slope = _evaluate(curves, terms, theta + terms.offset_rad - lag, n)
        return np.append(tau - got, (share @ tau - pinion_torque_Nmm) / width), slope

    res, slope = residual(theta, tau)
    for step in range(MAX_NEWTON_STEPS):
        if np.max(np.abs(res)) <= COUPLED_TOLERANCE * scale:
            lag = (m_rad @ tau)[terms.contact]
            return CoupledSolution(theta, tau, theta + terms.offset_rad - lag, step)
        jac = np.zeros((n + 1, n + 1))
        jac[:n, :n] = np.eye(n) + slope[:, None] * m_rad
        jac[:n, n] = -slope
        jac[n, :n] = share / width
        dx = np.linalg.solve(jac, -res)
        norm, t = float(np.max(np.abs(res))), 1.0
        while True:
            trial, tslope = residual(theta + t * dx[n], tau + t * dx[:n])
            if np.max(np.abs(trial)) < norm or t < 1e-4:
                break
            t *= 0.5
        theta, tau, res, slope = theta + t * dx[n], tau + t * dx[:n], trial, tslope
    raise ContactSolveError(f"{where}: the coupled sections did not balance in "
                            f"{MAX_NEWTON_STEPS} Newton steps (residual "
                            f"{np.max(np.abs(res)) / scale:.2e} of the mean torque); set "
                            "[mesh] face_coupling = \"none\" to use uncoupled sections")


def contact_teeth(curves, terms: SectionTerms, torque: np.ndarray, g_mm: np.ndarray,
                  pair: np.ndarray, base_pitch_mm: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(share, tooth, g) per contact and pinion tooth of its curve (its heavier term's):
    each tooth's share of the contact's load at its torque, which tooth pair it is
    (the contact's pair plus the tooth's place in the model), and the g it touches at."""
    n = len(torque)
    main = np.zeros(n, dtype=int)
    weight = np.full(n, -1.0)
    for t, (c, b) in enumerate(zip(terms.contact, terms.blend, strict=True)):
        if b > weight[c]:
            main[c], weight[c] = t, b
    rows = [curves[terms.curve[main[c]]] for c in range(n)]
    teeth = max(1 if r.tooth_offset is None else len(r.tooth_offset) for r in rows)
    share, tooth, g = np.zeros((n, teeth)), np.zeros((n, teeth), dtype=int), np.zeros((n, teeth))
    for c, curve in enumerate(rows):
        offset = (np.zeros(1) if curve.tooth_offset is None
                  else np.nan_to_num(curve.tooth_offset, nan=0.0))
        share[c, :len(offset)] = curve.shares_at(np.array([torque[c]]))[0]
        tooth[c, :len(offset)] = offset.astype(int) + int(pair[c])
        g[c, :len(offset)] = g_mm[c] + offset * base_pitch_mm
    return share, tooth, g


__all__ = ["BodyCoupling", "CoupledSolution", "FaceCoupling", "SectionTerms",
           "body_coupling", "contact_teeth", "coupled_torques", "coupling_at", "coupling_case",
           "coupling_for", "coupling_hats", "face_coupling", "plane_widths",
           "profile_radii", "term_values"]
