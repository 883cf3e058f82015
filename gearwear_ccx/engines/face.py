"""The load across the face width of the unworn pair under misalignment and crowning.

The face is a row of transverse sections, each the case's plane-strain model; they share
the pinion's rigid rotation and one torque balance, and each has its own initial gap
along the line of action: the misalignment f_ma linear across the face, each gear's lead
crowning C_beta as a parabola (0 in the middle, C_beta at the ends). A gap delta is
closed by a rotation delta / r_b1, so a section at z carries the torque per mm the
transverse model carries at the rotation theta - delta(z) / r_b1.

The sections are coupled only through that rotation (no shear across the face between
them): ISO 6336-1's own model of the face load factor, and exact for it. The transverse
model is solved at a few torques per position (the condensed engine, milliseconds
each), its torque against rotation interpolated monotonically, and theta found so that
the sections' torques sum to the position's torque; a point across the face then costs
no solve, so ``[mesh] face_points`` (default 41, trapezoidal rule) only sets how finely
the load is integrated and drawn. What the sections' coupling through the tooth would
add (a 3D tooth spreads a load peak over about a tooth height across the face) is not in
this model.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from ..common.errors import ContactSolveError
from ..common.progress import Reporter
from ..inputs.case import Case
from ..model.positions import Position, initial_angle_guess, torque_per_width
from ..wear.scene import ContactModel, Scene
from .condensed import START_MARGIN, CondensedBodies, placement
from .contact import ContactProblem, solve_contact
from .face_coupling import FaceCoupling, SectionTerms, coupled_torques, coupling_at
from .fields import Flanks, closing_angle
from .flank_faces import nodal_pressure

# the transverse model is solved at these multiples of the position's mean torque per mm
# (more are added above them when a section needs more)
TORQUE_SCALES = (0.05, 0.2, 0.5, 1.0, 1.6, 2.5, 4.0)
# theta is found to this share of the pinion's elastic angle at the mean torque
ANGLE_TOLERANCE = 1.0e-10


@dataclass(frozen=True)
class FacePoints:
    """Points across the face (z from its middle, mm), their trapezoidal weights (mm,
    summing to the face width) and their initial gap along the line of action (mm)."""

    z_mm: np.ndarray
    weight_mm: np.ndarray
    gap_mm: np.ndarray


def face_gap_mm(case: Case, z_mm: np.ndarray) -> np.ndarray:
    """The initial gap along the line of action at z (from the face's middle): the
    misalignment rising linearly from one face end (0) to the other (f_ma), both gears'
    crowning as parabolas from the middle."""
    b, face = case.face_width_mm, case.face
    crowning = face.pinion_crowning_mm + face.gear_crowning_mm
    return face.misalignment_mm * (z_mm / b + 0.5) + crowning * (2.0 * z_mm / b) ** 2


def face_points(case: Case) -> FacePoints:
    """The case's points across the face, their trapezoidal weights and gaps."""
    b, n = case.face_width_mm, case.mesh.face_points
    z = np.linspace(-0.5 * b, 0.5 * b, n)
    weight = np.full(n, b / (n - 1))
    weight[[0, -1]] *= 0.5
    return FacePoints(z, weight, face_gap_mm(case, z))


@dataclass(frozen=True)
class TorqueCurve:
    """The transverse model at one position: torque per mm of face against the pinion's
    rotation, from 0 at the rigid closing angle up, and the largest contact pressure."""

    angle_rad: np.ndarray  # increasing; the first is the closing angle
    torque_Nmm_per_mm: np.ndarray  # 0 first
    p_max_MPa: np.ndarray
    # with neighbouring teeth in the model: per solve (the rows after the closing one)
    # each pinion tooth's share of the normal force, and each tooth's place along the
    # path in base pitches from the position's contact (NaN: never loaded)
    tooth_share: np.ndarray | None = None
    tooth_offset: np.ndarray | None = None

    @cached_property
    def _torque_spline(self) -> PchipInterpolator:
        # built once per curve: the shared rotation's root search evaluates it thousands
        # of times (building it on every call was 3/4 of a light-load helical face)
        return PchipInterpolator(self.angle_rad, self.torque_Nmm_per_mm, extrapolate=False)

    @cached_property
    def _slope_spline(self) -> PchipInterpolator:
        return self._torque_spline.derivative()

    @cached_property
    def _peak_spline(self) -> PchipInterpolator:
        return PchipInterpolator(self.torque_Nmm_per_mm, self.p_max_MPa)

    def torque_at(self, angle_rad: np.ndarray) -> np.ndarray:
        """Torque per mm at rotations (0 below closing, the last slope beyond the last)."""
        a, t = self.angle_rad, self.torque_Nmm_per_mm
        x = np.asarray(angle_rad, dtype=float)
        inside = self._torque_spline(np.clip(x, a[0], a[-1]))
        slope = (t[-1] - t[-2]) / (a[-1] - a[-2])
        out = np.where(x > a[-1], t[-1] + slope * (x - a[-1]), inside)
        return np.where(x <= a[0], 0.0, out)

    def slope_at(self, angle_rad: np.ndarray) -> np.ndarray:
        """d(torque per mm)/d(rotation) at rotations (0 below closing, the last slope
        beyond the last): Newton's on the coupled sections."""
        a, t = self.angle_rad, self.torque_Nmm_per_mm
        x = np.asarray(angle_rad, dtype=float)
        inside = self._slope_spline(np.clip(x, a[0], a[-1]))
        slope = (t[-1] - t[-2]) / (a[-1] - a[-2])
        out = np.where(x > a[-1], slope, inside)
        return np.where(x <= a[0], 0.0, out)

    def shares_at(self, torque: np.ndarray) -> np.ndarray:
        """(n, teeth) each tooth's share at torques per mm (linear in the torque; a
        curve of one tooth pair: all on it)."""
        torque = np.atleast_1d(np.asarray(torque, dtype=float))
        if self.tooth_share is None:
            return np.ones((len(torque), 1))
        t = self.torque_Nmm_per_mm[1:]
        return np.column_stack([np.interp(torque, t, c) for c in self.tooth_share.T])

    def p_max_at(self, torque: np.ndarray) -> np.ndarray:
        """The largest contact pressure at a torque per mm (interpolated in the torque)."""
        return self._peak_spline(np.clip(torque, 0.0, self.torque_Nmm_per_mm[-1]))


@dataclass(frozen=True)
class _Solved:
    """One transverse solve: the rotation, the largest pressure and, with neighbouring
    teeth in the model, each pinion tooth's share of the normal force and its place
    along the path (in base pitches from the position's contact; NaN: unloaded)."""

    angle_rad: float
    p_max_MPa: float
    tooth_share: np.ndarray | None
    tooth_offset: np.ndarray | None


def _tooth_loads(scene: Scene, bodies: CondensedBodies, force: np.ndarray, g_mm: float
                 ) -> tuple[np.ndarray | None, np.ndarray | None]:
    chains = int(bodies.slave_chain.max()) + 1
    if chains == 1:
        return None, None
    f = np.hypot(*force.T)
    r = np.hypot(*bodies.slave.xy.T)  # the pinion's centre is its frame's origin
    load = np.bincount(bodies.slave_chain, f, minlength=chains)
    moment = np.bincount(bodies.slave_chain, f * r, minlength=chains)
    loaded = load > 1e-9 * max(float(load.sum()), 1e-300)
    radius = np.where(loaded, moment / np.where(loaded, load, 1.0), np.nan)
    g = np.where(loaded, scene.geo.g_at_pinion_radius(np.nan_to_num(radius, nan=1.0)),
                 np.nan)
    offset = np.round((g - g_mm) / scene.geo.pinion.base_pitch_mm)
    return load / max(float(load.sum()), 1e-300), offset


def _solve_at(scene: Scene, bodies: CondensedBodies, pos: Position, closing: float,
              torque: float, elastic_guess: float, where: str) -> _Solved:
    """The transverse model at ``torque`` per mm."""
    problem = ContactProblem(bodies.slave, bodies.master, placement(scene, pos.roll_rad),
                             torque, scene.case.wear.contact_stiffness_N_per_mm3,
                             scene.geo.pinion.base_radius_mm)
    sol = solve_contact(problem, closing + START_MARGIN * max(elastic_guess, 0.0), where,
                        closing_rad=closing)
    p = nodal_pressure(sol.slave_force, bodies.slave.normals, bodies.weights)
    share, offset = _tooth_loads(scene, bodies, sol.slave_force, pos.g_mm)
    return _Solved(sol.angle_rad, float(np.max(p, initial=0.0)), share, offset)


def torque_curve(scene: Scene, bodies: CondensedBodies, flanks: Flanks, pos: Position,
                 mean_torque: float, elastic_guess: float, label: str,
                 scales: tuple[float, ...] = TORQUE_SCALES) -> TorqueCurve:
    """The transverse model solved at ``scales`` times ``mean_torque`` per mm (the
    elastic angle guessed from the mean torque's ``elastic_guess``, proportionally)."""
    closing = closing_angle(scene, flanks, pos.roll_rad)
    torques, solved = [0.0], []
    for s in scales:
        where = f"{label}, g = {pos.g_mm:.3f} mm, {s:g} x the mean torque"
        solved.append(_solve_at(scene, bodies, pos, closing, s * mean_torque,
                                s * elastic_guess, where))
        torques.append(s * mean_torque)
    return _checked_curve(closing, torques, solved, pos, label)


def _checked_curve(closing: float, torques: list[float], solved: list[_Solved],
                   pos: Position, label: str) -> TorqueCurve:
    a = _increasing(np.array([closing, *(x.angle_rad for x in solved)]), pos, label)
    peaks = np.array([0.0, *(x.p_max_MPa for x in solved)])
    if solved[0].tooth_share is None:
        return TorqueCurve(a, np.asarray(torques, dtype=float), peaks)
    offsets = np.vstack([x.tooth_offset for x in solved])
    offset = np.array([np.nan if np.all(np.isnan(c)) else np.nanmedian(c)
                       for c in offsets.T])
    return TorqueCurve(a, np.asarray(torques, dtype=float), peaks,
                       np.vstack([x.tooth_share for x in solved]), offset)


def _increasing(angles: np.ndarray, pos: Position, label: str) -> np.ndarray:
    if np.any(np.diff(angles) <= 0.0):
        raise ContactSolveError(f"{label}, g = {pos.g_mm:.3f} mm: the transverse model's "
                                "rotation does not grow with its torque; refine the mesh")
    return angles


def extended_curve(curve: TorqueCurve, scene: Scene, bodies: CondensedBodies,
                   pos: Position, torque: float, elastic_guess: float, label: str
                   ) -> TorqueCurve:
    """``curve`` with one more solve, at ``torque`` per mm above its last (the elastic
    angle guessed in proportion to the curve's last)."""
    closing = float(curve.angle_rad[0])
    last = float(curve.torque_Nmm_per_mm[-1])
    guess = max(elastic_guess, (curve.angle_rad[-1] - closing) * torque / last)
    x = _solve_at(scene, bodies, pos, closing, torque, guess,
                  f"{label}, g = {pos.g_mm:.3f} mm, {torque:.4g} N mm per mm")
    angles = _increasing(np.append(curve.angle_rad, x.angle_rad), pos, label)
    torques = np.append(curve.torque_Nmm_per_mm, torque)
    peaks = np.append(curve.p_max_MPa, x.p_max_MPa)
    if curve.tooth_share is None:
        return TorqueCurve(angles, torques, peaks)
    offset = np.where(np.isnan(curve.tooth_offset), x.tooth_offset, curve.tooth_offset)
    return TorqueCurve(angles, torques, peaks, np.vstack([curve.tooth_share, x.tooth_share]),
                       offset)


def share_rotation(curve: TorqueCurve, points: FacePoints, total_torque_Nmm: float,
                   base_radius_mm: float) -> float:
    """The common rotation at which the points' torques sum to ``total_torque_Nmm``."""
    lag = points.gap_mm / base_radius_mm

    def excess(theta: float) -> float:
        return float(points.weight_mm @ curve.torque_at(theta - lag)) - total_torque_Nmm

    lo = curve.angle_rad[0] + float(lag.min())
    span = curve.angle_rad[-1] - curve.angle_rad[0]
    hi = curve.angle_rad[-1] + float(lag.max())
    while excess(hi) < 0.0:
        hi += span
    return brentq(excess, lo, hi, xtol=ANGLE_TOLERANCE * span, rtol=1e-15)


@dataclass(frozen=True)
class FacePosition:
    """One position of the pass across the face: per contact its load and largest
    pressure; a spur pair has one contact per point, a helical pair (engines/helical.py)
    one per point and tooth pair touching there (``point_index``, ``pair``, its g)."""

    g_mm: float
    angle_rad: float  # the common rotation
    torque_Nmm: float  # the position's torque over the whole face
    load_N_per_mm: np.ndarray  # per contact: torque per mm over r_b1
    p_max_MPa: np.ndarray  # per contact
    curve: TorqueCurve  # the transverse model's at g_mm
    point_index: np.ndarray | None = None  # None: contact i is point i
    pair: np.ndarray | None = None
    contact_g_mm: np.ndarray | None = None
    # a spur pair's coupled sections: spur_coupling's at this position (the run-in
    # solves the worn gaps with it); None: uncoupled
    coupling: Callable[[np.ndarray], np.ndarray] | None = None

    def contact_points(self, points: FacePoints) -> np.ndarray:
        """Each contact's point across the face (its index into ``points``)."""
        return np.arange(len(points.z_mm)) if self.point_index is None else self.point_index

    def contact_g(self) -> np.ndarray:
        """Each contact's g on its pair's path (a spur pair's: the position's)."""
        return (np.full(len(self.load_N_per_mm), self.g_mm) if self.contact_g_mm is None
                else self.contact_g_mm)

    def weights(self, points: FacePoints) -> np.ndarray:
        """Each contact's width across the face (mm)."""
        return points.weight_mm[self.contact_points(points)]

    def face_load_factor(self, points: FacePoints) -> float:
        """K_Hbeta: the largest load per unit length over the contacts' mean."""
        weight = self.weights(points)
        mean = float(weight @ self.load_N_per_mm) / float(weight.sum())
        return float(self.load_N_per_mm.max() / mean)


def face_torques(curve: TorqueCurve, points: FacePoints, total_Nmm: float,
                 base_radius_mm: float, coupling=None, where: str = "face"
                 ) -> tuple[float, np.ndarray]:
    """(the common rotation, each point's torque per mm) of the spur sections with
    their gaps on ``curve``; ``coupling`` (spur_coupling's): coupled."""
    theta = share_rotation(curve, points, total_Nmm, base_radius_mm)
    torque = curve.torque_at(theta - points.gap_mm / base_radius_mm)
    if coupling is None:
        return theta, torque
    sol = coupled_torques([curve], _spur_terms(points, base_radius_mm), coupling, total_Nmm,
                          base_radius_mm, theta, torque, where)
    return sol.angle_rad, sol.torque_Nmm_per_mm


def _spur_terms(points: FacePoints, base_radius_mm: float) -> SectionTerms:
    n = len(points.z_mm)
    return SectionTerms(np.arange(n), np.zeros(n, dtype=int), np.ones(n),
                        -points.gap_mm / base_radius_mm, points.weight_mm)


def spur_coupling(scene: Scene, coupling: FaceCoupling | None, points: FacePoints,
                  g_mm: float, curve: TorqueCurve):
    """The spur sections' coupling at a position (every point touches at ``g_mm``):
    face_coupling.coupling_at's function of the points' torques; None uncoupled."""
    if coupling is None:
        return None
    n = len(points.z_mm)
    return coupling_at(coupling, [curve], _spur_terms(points, scene.geo.pinion.base_radius_mm),
                       points.z_mm, points.weight_mm, np.full(n, g_mm),
                       np.zeros(n, dtype=int), scene.geo)


def solve_face_position(scene: Scene, bodies: CondensedBodies, flanks: Flanks,
                        pos: Position, points: FacePoints, elastic_guess: float,
                        label: str, coupling: FaceCoupling | None = None) -> FacePosition:
    """One position: the transverse curve (extended until the most loaded point lies
    inside it) and the face's common rotation; with ``coupling``, the sections coupled
    by the teeth's 3D stiffness (engines/face_coupling.py)."""
    case, rb = scene.case, scene.geo.pinion.base_radius_mm
    mean = torque_per_width(case, scene.geo, pos.g_mm)
    total = mean * case.face_width_mm
    curve = torque_curve(scene, bodies, flanks, pos, mean, elastic_guess, label)
    while True:  # the coupling reads the curve's tooth shares: made again when extended
        matrix = spur_coupling(scene, coupling, points, pos.g_mm, curve)
        theta, torque = face_torques(curve, points, total, rb, matrix,
                                     f"{label}, g = {pos.g_mm:.3f} mm")
        if torque.max() <= curve.torque_Nmm_per_mm[-1]:
            break
        curve = extended_curve(curve, scene, bodies, pos, 1.5 * float(torque.max()),
                               elastic_guess, label)
    return FacePosition(pos.g_mm, theta, total, torque / rb, curve.p_max_at(torque), curve,
                        coupling=matrix)


def face_pass(scene: Scene, model: ContactModel, bodies: CondensedBodies,
              positions: list[Position], report: Reporter | None = None,
              label: str = "face", coupling: FaceCoupling | None = None
              ) -> list[FacePosition]:
    """Every position of the pass across the face (``coupling``: solve_face_position)."""
    report = report or Reporter()
    flanks = Flanks.of(model)
    points = face_points(scene.case)
    elastic = initial_angle_guess(scene.case, scene.geo)
    report.pass_started(label, len(positions))
    out = []
    for pos in positions:
        t0 = time.perf_counter()
        result = solve_face_position(scene, bodies, flanks, pos, points, elastic, label,
                                     coupling)
        out.append(result)
        elastic = float(np.interp(1.0, result.curve.torque_Nmm_per_mm
                                  / torque_per_width(scene.case, scene.geo, pos.g_mm),
                                  result.curve.angle_rad - result.curve.angle_rad[0]))
        report.position_done(
            f"  {label} position {pos.index + 1}/{len(positions)} g = {pos.g_mm:7.3f} mm: "
            f"K_Hbeta {result.face_load_factor(points):.3f}, "
            f"{(time.perf_counter() - t0) * 1e3:.0f} ms")
    return out


def face_table(results: list[FacePosition], points: FacePoints) -> pd.DataFrame:
    """face.csv: one row per position and contact (a spur pair's: per point across the
    face; a helical pair's also per tooth pair, with its g on that pair's path)."""
    rows = []
    for r in results:
        at = r.contact_points(points)
        rows.append(pd.DataFrame({
            "g_mm": r.g_mm, "z_mm": points.z_mm[at], "gap_um": 1e3 * points.gap_mm[at],
            "pair": 0 if r.pair is None else r.pair, "contact_g_mm": r.contact_g(),
            "load_N_per_mm": r.load_N_per_mm, "p_max_MPa": r.p_max_MPa}))
    return pd.concat(rows, ignore_index=True)


def secant_stiffness(result: FacePosition, case: Case, base_radius_mm: float) -> float:
    """The transverse model's mesh stiffness at the position's mean load, N/(mm um): the
    normal load per mm over the approach along the line of action it takes."""
    curve = result.curve
    mean = result.torque_Nmm / case.face_width_mm
    angle = float(np.interp(mean, curve.torque_Nmm_per_mm, curve.angle_rad))
    approach_um = 1e3 * base_radius_mm * (angle - curve.angle_rad[0])
    return mean / base_radius_mm / approach_um if approach_um > 0.0 else math.nan


__all__ = ["FacePoints", "FacePosition", "TorqueCurve", "extended_curve", "face_gap_mm",
           "face_pass", "face_points", "face_table", "face_torques", "secant_stiffness",
           "share_rotation", "solve_face_position", "spur_coupling", "torque_curve"]
