"""The load along the contact lines of a helical pair, unworn, in transverse sections.

A helical pair's transverse section is the same at every point across the face, only
turned: the point at z meets its mate at g(z) = g0 + z tan(beta_b) along the path of
contact when the middle of the face is at g0 (the contact lines lie across the plane of
action at beta_b). So the transverse model, solved once at the pass's positions (torque
against rotation, engines/face.TorqueCurve), gives every section: its torque is the
curves' at g(z), blended linearly between the two positions around it at the same
elastic angle. All sections share the pinion's rigid rotation and one torque balance
(misalignment and crowning add their gap as on a spur pair).

Which tooth pair a section belongs to: with the one-tooth-pair model (the seed's
set-up), every pair whose path covers g(z) + k p_bt for some k touches there, each with
the one pair's curve, so the pairs in the plane of action share the load (a spur pair
in this model keeps the seed's: its one pair carries the whole load); with neighbouring
teeth in the model, its curves already hold their load sharing, and g(z) is taken back
into one base pitch around the middle of the pass. The sections are coupled through the
rotation only, as in engines/face.py: a 3D tooth's shear across the face is not in it.

The load per unit length of contact line (normal to the flank) is the transverse load
per unit face width, F_bt / b = F_bn / (b / cos beta_b), so a section's torque per mm
over r_b1 is it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from ..common.progress import Reporter
from ..gear.geometry import PairGeometry
from ..inputs.case import Case
from ..model.positions import (
    Position,
    friction_load_factor,
    initial_angle_guess,
    torque_per_width,
)
from ..wear.scene import ContactModel, Scene
from .condensed import CondensedBodies
from .face import (
    ANGLE_TOLERANCE,
    FacePoints,
    FacePosition,
    TorqueCurve,
    extended_curve,
    face_points,
    torque_curve,
)
from .face_coupling import (
    FaceCoupling,
    SectionTerms,
    coupled_torques,
    coupling_at,
    term_values,
)
from .fields import Flanks

# a contact carrying less than this share of the mean load per unit length is unloaded
UNLOADED_SHARE = 1.0e-6


@dataclass(frozen=True)
class Contacts:
    """Where the face's points touch at one position: per contact, its point across the
    face, its tooth pair (0 the reference pair, +-1 the ones a base pitch along) and its
    g on that pair's path."""

    point: np.ndarray
    pair: np.ndarray
    g_mm: np.ndarray


@dataclass(frozen=True)
class FlankGap:
    """A gap (mm) over the flank beyond the sections' own, per g on the path and point
    across the face (the run-in's wear gap): every tooth pair reads it at its own g."""

    g_mm: np.ndarray  # (n_g,) increasing
    gap_mm: np.ndarray  # (n_g, points)

    def at(self, contacts: Contacts) -> np.ndarray:
        out = np.zeros(len(contacts.g_mm))
        for j in np.unique(contacts.point):
            on = contacts.point == j
            out[on] = np.interp(contacts.g_mm[on], self.g_mm, self.gap_mm[:, j])
        return out


def contacts_at(g0_mm: float, points: FacePoints, geo: PairGeometry,
                span_mm: tuple[float, float], one_pair_model: bool,
                pairs: tuple[int, ...] | None = None) -> Contacts:
    """The contacts with the middle of the face at ``g0_mm``; ``span_mm`` the range the
    transverse curves cover (the pass's); ``pairs``: only these tooth pairs (of the
    one-pair model; None: every pair that touches)."""
    g = g0_mm + points.z_mm * math.tan(geo.base_helix_angle_rad)
    pb = geo.pinion.base_pitch_mm
    lo, hi = span_mm
    index = np.arange(len(g))
    if not one_pair_model:
        start = 0.5 * (lo + hi) - 0.5 * pb
        k = np.floor((g - start) / pb)
        return Contacts(index, (-k).astype(int), g - k * pb)
    found = []
    for k in range(math.floor((lo - g.max()) / pb), math.ceil((hi - g.min()) / pb) + 1):
        if pairs is not None and k not in pairs:
            continue
        gk = g + k * pb
        keep = (gk >= lo) & (gk <= hi)
        found.append((index[keep], np.full(int(keep.sum()), k), gk[keep]))
    point, pair, gk = (np.concatenate(parts) for parts in zip(*found, strict=True))
    return Contacts(point, pair, gk)


@dataclass
class CurveGrid:
    """The transverse model's torque curves at the pass's positions (g increasing); a
    curve is replaced by a longer one when a section needs more torque than it holds."""

    g_mm: np.ndarray
    curves: list[TorqueCurve]

    def bracket(self, g_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the curve below each g, the share of the one above)."""
        i = np.clip(np.searchsorted(self.g_mm, g_mm, side="right") - 1, 0, len(self.g_mm) - 2)
        share = (g_mm - self.g_mm[i]) / (self.g_mm[i + 1] - self.g_mm[i])
        return i, np.clip(share, 0.0, 1.0)

    def closing(self) -> np.ndarray:
        return np.array([c.angle_rad[0] for c in self.curves])


def _terms(grid: CurveGrid, contacts: Contacts, points: FacePoints, geo: PairGeometry,
           mu: float, flank_gap: FlankGap | None = None) -> SectionTerms:
    i, s = grid.bracket(contacts.g_mm)
    closing = grid.closing()
    blended = (1.0 - s) * closing[i] + s * closing[i + 1]
    gap = points.gap_mm[contacts.point]
    if flank_gap is not None:
        gap = gap + flank_gap.at(contacts)
    lag = gap / geo.pinion.base_radius_mm
    friction = np.array([friction_load_factor(geo, float(g), mu) for g in contacts.g_mm])
    n = len(contacts.g_mm)
    both = np.concatenate
    curve = both([i, i + 1])
    offset = both([-lag - blended, -lag - blended]) + closing[curve]
    share = both([points.weight_mm[contacts.point] / friction] * 2)
    return SectionTerms(both([np.arange(n)] * 2), curve, both([1.0 - s, s]), offset, share)


def _term_torques(grid: CurveGrid, terms: SectionTerms, angles: np.ndarray) -> np.ndarray:
    """Each term's curve torque per mm at its rotation ``angles``."""
    return term_values(grid.curves, terms, angles)


def _curve_torques(grid: CurveGrid, terms: SectionTerms, theta: float) -> np.ndarray:
    """Each term's curve torque per mm at the common rotation ``theta``."""
    return _term_torques(grid, terms, theta + terms.offset_rad)


def _pinion_torque(grid: CurveGrid, terms: SectionTerms, theta: float) -> float:
    return float(np.sum(terms.blend * terms.pinion_share_mm
                        * _curve_torques(grid, terms, theta)))


def shared_rotation(grid: CurveGrid, terms: SectionTerms, pinion_torque_Nmm: float) -> float:
    """The common rotation at which the contacts carry the pinion's torque."""
    used = terms.blend > 0.0
    first = np.array([grid.curves[j].angle_rad[0] for j in terms.curve])
    last = np.array([grid.curves[j].angle_rad[-1] for j in terms.curve])
    lo = float(np.min((first - terms.offset_rad)[used]))
    hi = float(np.max((last - terms.offset_rad)[used]))
    span = hi - lo
    while _pinion_torque(grid, terms, hi) < pinion_torque_Nmm:
        hi += span
    return brentq(lambda t: _pinion_torque(grid, terms, t) - pinion_torque_Nmm, lo, hi,
                  xtol=ANGLE_TOLERANCE * span, rtol=1e-15)


def _short_curves(grid: CurveGrid, terms: SectionTerms, angles: np.ndarray
                  ) -> dict[int, float]:
    """Curves a term runs past the end of (at its rotation ``angles``), with the torque
    per mm it needs there."""
    short: dict[int, float] = {}
    for angle, j, blend in zip(angles, terms.curve, terms.blend, strict=True):
        curve = grid.curves[j]
        if blend > 0.0 and angle > curve.angle_rad[-1]:
            torque = float(curve.torque_at(np.array([angle]))[0])
            short[int(j)] = max(short.get(int(j), 0.0), torque)
    return short


def one_pair_model(case: Case) -> bool:
    """Whether the case's model holds one tooth pair (the seed's set-up), whose curves
    are summed over the pairs touching; else its neighbouring teeth share the load."""
    return max(case.mesh.pinion_teeth, case.mesh.gear_teeth) == 1


@dataclass(frozen=True)
class HelicalSetting:
    """What the helical pass needs besides the scene: the sections, the curves' span
    and which model of the pairs (engines/helical module docstring)."""

    points: FacePoints
    span_mm: tuple[float, float]
    one_pair_model: bool
    # only these tooth pairs of the one-pair model (the 3D check of one tooth pair
    # alone); None: every pair that touches
    pairs: tuple[int, ...] | None = None
    flank_gap: FlankGap | None = None  # the run-in's wear gap over the flank
    # the one-pair model's coupling per face position (its contacts stay where they
    # are, so the run-in's passes make each once); None: not kept
    coupling_cache: dict | None = None


def solve_helical_position(scene: Scene, bodies: CondensedBodies, grid: CurveGrid,
                           g0_mm: float, setting: HelicalSetting, elastic_guess: float,
                           label: str, coupling: FaceCoupling | None = None
                           ) -> FacePosition:
    """The face with its middle at ``g0_mm``: the common rotation, each contact's load
    per unit length and largest pressure (curves extended as the contacts need); with
    ``coupling``, the sections coupled by the teeth's 3D stiffness."""
    case, geo = scene.case, scene.geo
    contacts = contacts_at(g0_mm, setting.points, geo, setting.span_mm,
                           setting.one_pair_model, setting.pairs)
    while True:
        terms = _terms(grid, contacts, setting.points, geo, case.wear.friction_coefficient,
                       setting.flank_gap)
        theta = shared_rotation(grid, terms, case.torque_Nmm)
        angles = theta + terms.offset_rad
        if coupling is not None:
            matrix = _coupling(coupling, grid, terms, contacts, setting, g0_mm, geo)
            start = np.bincount(terms.contact, terms.blend * _term_torques(grid, terms, angles),
                                minlength=len(contacts.g_mm))
            sol = coupled_torques(grid.curves, terms, matrix, case.torque_Nmm,
                                  geo.pinion.base_radius_mm, theta, start,
                                  f"{label}, g = {g0_mm:.3f} mm")
            theta, angles = sol.angle_rad, sol.term_angle_rad
        short = _short_curves(grid, terms, angles)
        if not short:
            break
        for j, torque in short.items():
            pos = Position(j, float(grid.g_mm[j]), geo.pinion_roll_for_g(float(grid.g_mm[j])))
            grid.curves[j] = extended_curve(grid.curves[j], scene, bodies, pos,
                                            1.5 * torque, elastic_guess, label)
    return _position(grid, terms, contacts, g0_mm, theta, angles, case.torque_Nmm,
                     geo.pinion.base_radius_mm)


def _coupling(coupling: FaceCoupling, grid: CurveGrid, terms: SectionTerms,
              contacts: Contacts, setting: HelicalSetting, g0_mm: float, geo: PairGeometry):
    """The contacts' coupling (face_coupling.coupling_at), kept in the setting's cache
    for the one-pair model, whose contacts at a position never move."""
    cache = setting.coupling_cache if setting.one_pair_model else None
    if cache is not None and g0_mm in cache:
        return cache[g0_mm]
    points = setting.points
    matrix = coupling_at(coupling, grid.curves, terms, points.z_mm[contacts.point],
                         points.weight_mm[contacts.point], contacts.g_mm, contacts.pair,
                         geo)
    if cache is not None:
        cache[g0_mm] = matrix
    return matrix


def _position(grid: CurveGrid, terms: SectionTerms, contacts: Contacts, g0_mm: float,
              theta: float, angles: np.ndarray, pinion_torque_Nmm: float,
              base_radius_mm: float) -> FacePosition:
    torques = _term_torques(grid, terms, angles)
    n = len(contacts.g_mm)
    torque = np.bincount(terms.contact, terms.blend * torques, minlength=n)
    peaks = np.array([grid.curves[j].p_max_at(np.array([t]))[0] if b > 0.0 else 0.0
                      for j, t, b in zip(terms.curve, torques, terms.blend,
                                                 strict=True)])
    p_max = np.bincount(terms.contact, terms.blend * peaks, minlength=n)
    nearest = int(np.argmin(np.abs(grid.g_mm - g0_mm)))
    return FacePosition(g0_mm, theta, pinion_torque_Nmm, torque / base_radius_mm, p_max,
                        grid.curves[nearest], contacts.point, contacts.pair, contacts.g_mm)


def curve_grid(scene: Scene, bodies: CondensedBodies, flanks: Flanks,
               positions: list[Position], report: Reporter, label: str) -> CurveGrid:
    """The transverse model's torque curves at the pass's positions."""
    elastic = initial_angle_guess(scene.case, scene.geo)
    report.pass_started(f"{label} curves", len(positions))
    curves = []
    for pos in positions:
        t0 = time.perf_counter()
        mean = torque_per_width(scene.case, scene.geo, pos.g_mm)
        curve = torque_curve(scene, bodies, flanks, pos, mean, elastic, label)
        curves.append(curve)
        elastic = float(np.interp(mean, curve.torque_Nmm_per_mm,
                                  curve.angle_rad - curve.angle_rad[0]))
        report.position_done(f"  {label} curve {pos.index + 1}/{len(positions)} g = "
                             f"{pos.g_mm:7.3f} mm, {(time.perf_counter() - t0) * 1e3:.0f} ms")
    return CurveGrid(np.array([p.g_mm for p in positions]), curves)


def face_on_grid(scene: Scene, bodies: CondensedBodies, grid: CurveGrid,
                 positions: list[Position], points: FacePoints, label: str = "face",
                 coupling: FaceCoupling | None = None, pairs: tuple[int, ...] | None = None,
                 flank_gap: FlankGap | None = None, coupling_cache: dict | None = None
                 ) -> list[FacePosition]:
    """The helical face (sections ``points``) with its middle at every position, on the
    pass's curves (extended in place where a section needs more torque); ``coupling``:
    solve_helical_position; ``pairs``, ``flank_gap``, ``coupling_cache``: HelicalSetting's."""
    case = scene.case
    setting = HelicalSetting(points, (float(grid.g_mm[0]), float(grid.g_mm[-1])),
                             one_pair_model(case), pairs, flank_gap, coupling_cache)
    elastic = initial_angle_guess(case, scene.geo)
    out = [solve_helical_position(scene, bodies, grid, pos.g_mm, setting, elastic, label,
                                  coupling) for pos in positions]
    return [replace(r, curve=grid.curves[int(np.argmin(np.abs(grid.g_mm - r.g_mm)))])
            for r in out]


def helical_pass(scene: Scene, model: ContactModel, bodies: CondensedBodies,
                 positions: list[Position], report: Reporter | None = None,
                 label: str = "face", coupling: FaceCoupling | None = None
                 ) -> list[FacePosition]:
    """The helical face with its middle at every position of the pass."""
    grid = curve_grid(scene, bodies, Flanks.of(model), positions, report or Reporter(),
                      label)
    return face_on_grid(scene, bodies, grid, positions, face_points(scene.case), label,
                        coupling)


def contact_line_length_mm(result: FacePosition, points: FacePoints, geo: PairGeometry,
                           loaded_only: bool) -> float:
    """The contact lines' length in the plane of action (each section's width over
    cos(beta_b)): all of them, or those carrying load."""
    weight = result.weights(points)
    if loaded_only:
        mean = float(weight @ result.load_N_per_mm) / float(weight.sum())
        weight = weight[result.load_N_per_mm > UNLOADED_SHARE * mean]
    return float(weight.sum()) / math.cos(geo.base_helix_angle_rad)


__all__ = ["Contacts", "CurveGrid", "FlankGap", "HelicalSetting", "contact_line_length_mm",
           "contacts_at", "curve_grid", "face_on_grid", "helical_pass", "one_pair_model",
           "shared_rotation", "solve_helical_position"]
