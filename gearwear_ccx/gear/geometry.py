"""Involute spur gear geometry: generated tooth outlines and the pair's line of action.

Conventions (used by every later stage):

* The pinion centre is the origin, the gear centre is at ``(a, 0)``.
* The pinion drives, turning counter-clockwise; its active flank is the leading,
  (+y side) flank of each tooth. The gear turns clockwise.
* The line of action runs from the pinion's tangent point ``T1 = r_b1 (cos a_w, -sin a_w)``
  up-right through the pitch point ``C = (r_w1, 0)`` to ``T2``. A contact point is named by
  its distance ``g`` from T1 (mm); on the pinion flank it lies at radius
  ``sqrt(r_b1^2 + g^2)``; the flank's radius of curvature there is ``g``.
* Roll angle ``phi = 0`` puts the reference tooth pair's active flanks through C.

Tooth outlines are generated exactly: involute flanks and the trochoidal root fillet that
the basic rack's tip radius cuts while rolling on the reference circle (the envelope of the
tool tip circle), not an arc fit. Reference for the relations used: ISO 21771 (gear
geometry), DIN 3960; Ohlendorf's degree of tooth loss as quoted in VDI 2736-2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..common.errors import GeometryError
from .relief import TipRelief, start_radius


def involute(alpha_rad: float) -> float:
    """inv(alpha) = tan(alpha) - alpha."""
    return math.tan(alpha_rad) - alpha_rad


def inverse_involute(value: float) -> float:
    """alpha with inv(alpha) = value (Newton iteration, converges from a cube-root start)."""
    if value < 0.0:
        raise ValueError("involute function value must be non-negative")
    alpha = (3.0 * value) ** (1.0 / 3.0)
    for _ in range(50):
        f = involute(alpha) - value
        step = f / math.tan(alpha) ** 2 if alpha > 0 else 0.0
        alpha -= step
        if abs(step) < 1e-15:
            break
    return alpha


@dataclass(frozen=True)
class BasicRack:
    """Basic rack profile in multiples of the module (ISO 53 profile A by default)."""

    addendum: float = 1.0  # h_aP / m: the gear's addendum for zero shift
    dedendum: float = 1.25  # h_fP / m: the gear's dedendum (the tool's addendum)
    root_radius: float = 0.38  # rho_fP / m: tool tip radius, generates the root fillet


@dataclass(frozen=True)
class GearSpec:
    """What defines one gear of the pair (input to the geometry)."""

    teeth: int
    profile_shift: float = 0.0
    tooth_thinning_mm: float = 0.0  # reduction of the circular tooth thickness (backlash)
    tip_edge_radius_mm: float = 0.0  # rounding of the tip corners (0: sharp, as cut)
    tip_relief_mm: float = 0.0  # C_a, normal to the flank at the tip (0: none)
    # where the relief starts: a diameter or a roll length (neither: the outer point of
    # single contact), and how it grows (gear/relief.py)
    tip_relief_start_diameter_mm: float | None = None
    tip_relief_start_roll_mm: float | None = None
    tip_relief_shape: str = "linear"


@dataclass(frozen=True)
class PairSpec:
    """What defines the pair (input to the geometry)."""

    module_mm: float
    pressure_angle_deg: float
    pinion: GearSpec
    gear: GearSpec
    rack: BasicRack = BasicRack()
    center_distance_mm: float | None = None  # None: zero-backlash working distance
    # the pinion's helix angle at the reference circle (> 0 right hand, the gear the
    # other hand); module_mm, pressure_angle_deg, the rack and the shifts are normal ones
    helix_angle_deg: float = 0.0


@dataclass(frozen=True)
class GearGeometry:
    """Derived sizes of one gear (mm, rad)."""

    teeth: int
    module_mm: float
    profile_shift: float
    generating_shift: float  # shift of the tool when cutting, includes thinning
    pressure_angle_rad: float
    rack: BasicRack
    reference_radius_mm: float
    base_radius_mm: float
    tip_radius_mm: float
    root_radius_mm: float
    form_radius_mm: float  # where the involute meets the root fillet
    reference_thickness_mm: float  # circular tooth thickness at the reference circle
    tip_thickness_mm: float
    base_pitch_mm: float
    tip_edge_radius_mm: float = 0.0
    tip_form_radius_mm: float = 0.0  # where the involute ends: the tip, or the rounding
    tip_relief: TipRelief | None = None  # the flank's tip relief (None: none)

    @property
    def half_angle_reference_rad(self) -> float:
        return self.reference_thickness_mm / (2.0 * self.reference_radius_mm)

    def half_thickness_angle(self, radius_mm: np.ndarray | float) -> np.ndarray:
        """Half tooth thickness angle at the given radii (involute region)."""
        r = np.asarray(radius_mm, dtype=float)
        alpha_y = np.arccos(np.clip(self.base_radius_mm / r, -1.0, 1.0))
        inv_a = involute(self.pressure_angle_rad)
        half = self.half_angle_reference_rad + inv_a - (np.tan(alpha_y) - alpha_y)
        return half if self.tip_relief is None else half - self.tip_relief.angle_rad(r)

    def thickness_at(self, radius_mm: float) -> float:
        """Circular tooth thickness (mm) at a radius in the involute region."""
        return float(2.0 * radius_mm * self.half_thickness_angle(radius_mm))


@dataclass(frozen=True)
class LineOfAction:
    """Points of the path of contact as distances g (mm) from the pinion tangent point T1.

    A: start of contact (gear tip), B: start of single-pair contact, C: pitch point,
    D: end of single-pair contact, E: end of contact (pinion tip).
    """

    length_T1T2_mm: float
    g_A_mm: float
    g_B_mm: float
    g_C_mm: float
    g_D_mm: float
    g_E_mm: float

    def as_dict(self) -> dict[str, float]:
        return {"A": self.g_A_mm, "B": self.g_B_mm, "C": self.g_C_mm,
                "D": self.g_D_mm, "E": self.g_E_mm}


@dataclass(frozen=True)
class PairGeometry:
    """The meshing pair: both gears, working conditions and the path of contact."""

    pinion: GearGeometry
    gear: GearGeometry
    center_distance_mm: float
    working_pressure_angle_rad: float
    working_radius_pinion_mm: float
    working_radius_gear_mm: float
    line_of_action: LineOfAction
    contact_ratio: float
    approach_ratio: float  # epsilon_1: (g_C - g_A) / p_b
    recess_ratio: float  # epsilon_2: (g_E - g_C) / p_b
    backlash_circumferential_mm: float
    tip_clearance_pinion_mm: float  # pinion tip to gear root
    tip_clearance_gear_mm: float  # gear tip to pinion root
    warnings: tuple[str, ...] = field(default_factory=tuple)
    # a helical pair: the gears above are its transverse section (module m_t, pressure
    # angle alpha_t); the helix at the reference circle (signed: the pinion's hand) and
    # the normal module; 0 and the module for a spur pair
    helix_angle_rad: float = 0.0
    normal_module_mm: float = 0.0

    @property
    def base_helix_angle_rad(self) -> float:
        """beta_b: tan(beta_b) = tan(beta) cos(alpha_t) (signed as the helix)."""
        return math.atan(math.tan(self.helix_angle_rad)
                         * math.cos(self.pinion.pressure_angle_rad))

    def overlap_ratio(self, face_width_mm: float) -> float:
        """eps_beta = b sin|beta| / (pi m_n)."""
        return (face_width_mm * abs(math.sin(self.helix_angle_rad))
                / (math.pi * self.normal_module_mm))

    @property
    def gear_ratio(self) -> float:
        return self.gear.teeth / self.pinion.teeth

    def pinion_radius_at(self, g_mm: np.ndarray | float) -> np.ndarray:
        """Pinion radius of the contact point at distance g from T1."""
        return np.hypot(self.pinion.base_radius_mm, np.asarray(g_mm, dtype=float))

    def g_at_pinion_radius(self, radius_mm: np.ndarray | float) -> np.ndarray:
        """Inverse of :meth:`pinion_radius_at` (radius must be >= base radius)."""
        r = np.asarray(radius_mm, dtype=float)
        return np.sqrt(np.maximum(r**2 - self.pinion.base_radius_mm**2, 0.0))

    def gear_radius_at(self, g_mm: np.ndarray | float) -> np.ndarray:
        """Gear radius of the contact point at distance g from T1: its distance from T2,
        T1T2 - g, is the gear flank's curvature radius there."""
        rho2 = self.line_of_action.length_T1T2_mm - np.asarray(g_mm, dtype=float)
        return np.hypot(self.gear.base_radius_mm, rho2)

    def g_at_gear_radius(self, radius_mm: np.ndarray | float) -> np.ndarray:
        """Where on the line of action (g from T1) the gear flank point at this radius about
        the gear centre meets the pinion: g = T1T2 - sqrt(r^2 - r_b2^2). Inverse of
        :meth:`gear_radius_at`; a radius below the base circle is taken as at it."""
        r = np.asarray(radius_mm, dtype=float)
        rho2 = np.sqrt(np.maximum(r**2 - self.gear.base_radius_mm**2, 0.0))
        return self.line_of_action.length_T1T2_mm - rho2

    def point_on_line_of_action(self, g_mm: np.ndarray | float) -> np.ndarray:
        """Cartesian point(s) (x, y) at distance g from T1, in the pair frame."""
        a = self.working_pressure_angle_rad
        rb = self.pinion.base_radius_mm
        g = np.atleast_1d(np.asarray(g_mm, dtype=float))
        t1 = np.array([rb * math.cos(a), -rb * math.sin(a)])
        direction = np.array([math.sin(a), math.cos(a)])
        return t1[None, :] + g[:, None] * direction[None, :]

    def gear_angle_for(self, pinion_roll_rad: float) -> float:
        """Gear rotation (clockwise negative) that keeps the pair in mesh."""
        return -pinion_roll_rad * self.pinion.teeth / self.gear.teeth

    def pinion_roll_for_g(self, g_mm: float) -> float:
        """Pinion roll angle at which the reference flank touches the line at g."""
        return (g_mm - self.line_of_action.g_C_mm) / self.pinion.base_radius_mm


def tooth_loss_degree(geo: PairGeometry) -> float:
    """Ohlendorf's H_V, a property of the pair: pi (u + 1) / (z1 u cos(beta_b))
    (1 - eps_alpha + eps_1^2 + eps_2^2) with the transverse contact ratios (a helical
    pair's normal force is F_bt / cos(beta_b) at the same sliding speed; spur: cos = 1)."""
    u = geo.gear.teeth / geo.pinion.teeth
    e1, e2 = geo.approach_ratio, geo.recess_ratio
    helix = math.cos(geo.base_helix_angle_rad)
    return math.pi * (u + 1.0) / (geo.pinion.teeth * u * helix) * (
        1.0 - geo.contact_ratio + e1**2 + e2**2)



def _gear_geometry(
    spec: GearSpec, module_mm: float, alpha: float, rack: BasicRack, name: str
) -> GearGeometry:
    m, z, x = module_mm, spec.teeth, spec.profile_shift
    if z < 5:
        raise GeometryError(f"{name}.teeth = {z}: a spur gear needs at least 5 teeth")
    r = m * z / 2.0
    rb = r * math.cos(alpha)
    # Thinning is made by feeding the tool deeper: an equivalent smaller generating shift.
    x_gen = x - spec.tooth_thinning_mm / (2.0 * m * math.tan(alpha))
    ra = r + (rack.addendum + x) * m
    rf = r - (rack.dedendum - x_gen) * m
    s_ref = m * (math.pi / 2.0 + 2.0 * x_gen * math.tan(alpha))
    if rf <= 0:
        raise GeometryError(f"{name}: root radius {rf:.3f} mm is not positive; "
                            "increase teeth or profile_shift")
    # Lowest generated involute point: the tool's flank/tip-radius tangent point.
    rho = rack.root_radius * m
    depth_below_pitch = (rack.dedendum - x_gen) * m - rho + rho * math.sin(alpha)
    g_form = r * math.sin(alpha) - depth_below_pitch / math.sin(alpha)
    if g_form < 0.0:
        x_min = (rack.dedendum - rack.root_radius * (1 - math.sin(alpha))
                 - z / 2.0 * math.sin(alpha) ** 2)
        raise GeometryError(
            f"{name}: {z} teeth with profile_shift {x:g} are undercut by the rack "
            f"(the trochoid cuts the involute); use profile_shift >= {x_min:.3f} "
            "or more teeth")
    r_form = math.hypot(rb, g_form)
    geo = GearGeometry(
        teeth=z, module_mm=m, profile_shift=x, generating_shift=x_gen,
        pressure_angle_rad=alpha, rack=rack, reference_radius_mm=r, base_radius_mm=rb,
        tip_radius_mm=ra, root_radius_mm=rf, form_radius_mm=r_form,
        reference_thickness_mm=s_ref, tip_thickness_mm=0.0, base_pitch_mm=math.pi * m
        * math.cos(alpha),
    )
    s_tip = geo.thickness_at(ra)
    if s_tip <= 0.0:
        raise GeometryError(
            f"{name}: the tooth is pointed (tip thickness {s_tip:.3f} mm at tip radius "
            f"{ra:.3f} mm); reduce profile_shift ({x:g}) or the addendum")
    geo = GearGeometry(**{**geo.__dict__, "tip_thickness_mm": s_tip,
                          "tip_edge_radius_mm": spec.tip_edge_radius_mm,
                          "tip_form_radius_mm": ra})
    if spec.tip_edge_radius_mm > 0.0:
        r_t, _ = _tip_rounding(geo, name)
        geo = GearGeometry(**{**geo.__dict__, "tip_form_radius_mm": r_t})
    return geo


def _with_tip_relief(gear: GearGeometry, spec: GearSpec, single_contact_radius_mm: float,
                     working_radius_mm: float, name: str) -> GearGeometry:
    """``gear`` with the spec's tip relief (unchanged without one): its start checked to
    lie above the working pitch circle (the teeth meet unrelieved at the pitch point)
    and below the tip, the tip thickness and a rounding's tangent point on the relieved
    flank."""
    if spec.tip_relief_mm <= 0.0:
        return gear
    r_start = start_radius(gear.base_radius_mm, spec.tip_relief_start_diameter_mm,
                           spec.tip_relief_start_roll_mm, single_contact_radius_mm)
    where = f"{name}.tip_relief_start"
    if not working_radius_mm < r_start < gear.tip_form_radius_mm:
        raise GeometryError(
            f"{where}: the relief would start at diameter {2.0 * r_start:.3f} mm; it must "
            f"start above the working pitch diameter {2.0 * working_radius_mm:.3f} mm and "
            f"below the tip's involute end {2.0 * gear.tip_form_radius_mm:.3f} mm")
    relief = TipRelief(spec.tip_relief_mm, r_start, gear.tip_radius_mm, gear.base_radius_mm,
                       spec.tip_relief_shape)
    geo = GearGeometry(**{**gear.__dict__, "tip_relief": relief})
    s_tip = geo.thickness_at(gear.tip_radius_mm)
    if s_tip < 0.5 * gear.tip_thickness_mm:
        raise GeometryError(
            f"{name}.tip_relief_um = {1e3 * spec.tip_relief_mm:g} takes more than half the "
            f"tip thickness ({gear.tip_thickness_mm:.3f} mm); use a smaller relief")
    geo = GearGeometry(**{**geo.__dict__, "tip_thickness_mm": s_tip})
    if gear.tip_edge_radius_mm > 0.0:
        r_t, _ = _tip_rounding(geo, name)
        geo = GearGeometry(**{**geo.__dict__, "tip_form_radius_mm": r_t})
    return geo


def _flank_point_and_inward_normal(gear: GearGeometry, r: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """Right flank point at radius r (tooth centre line on +y) and its inward unit normal."""
    psi = float(gear.half_thickness_angle(r))
    p = np.array([r * math.sin(psi), r * math.cos(psi)])
    eps = 1e-6 * gear.module_mm
    psi2 = float(gear.half_thickness_angle(r + eps))
    t = np.array([(r + eps) * math.sin(psi2), (r + eps) * math.cos(psi2)]) - p
    t /= np.linalg.norm(t)
    n_in = np.array([-t[1], t[0]])  # tangent turned left: towards the centre line
    if n_in[0] > 0:
        n_in = -n_in
    return p, n_in


MIN_TIP_EDGE_MODULES = 1e-4  # the smallest tip rounding modelled, in modules


def _tip_rounding(gear: GearGeometry, name: str = "gear") -> tuple[float, np.ndarray]:
    """Radius where a tip edge circle of the given radius touches the involute, and its
    centre (tooth centre line on +y): tangent to the flank and, inside, to the tip circle."""
    from scipy.optimize import brentq

    rho, ra = gear.tip_edge_radius_mm, gear.tip_radius_mm

    def f(r: float) -> float:
        p, n_in = _flank_point_and_inward_normal(gear, r)
        return float(np.linalg.norm(p + rho * n_in)) - (ra - rho)

    lo = gear.form_radius_mm
    if rho >= 0.5 * gear.tip_thickness_mm or f(lo) >= 0.0:
        raise GeometryError(
            f"{name}.tip_edge_radius_mm = {rho:g} does not fit the tooth tip (tip thickness "
            f"{gear.tip_thickness_mm:.3f} mm); use a smaller rounding")
    # the flank's tangent is taken over 1e-6 module: a rounding not far above it is lost
    # in rounding error (no root between the form and the tip radius)
    least = MIN_TIP_EDGE_MODULES * gear.module_mm
    if rho < least or f(ra) <= 0.0:
        raise GeometryError(
            f"{name}.tip_edge_radius_mm = {rho:g} is too small to model (below "
            f"{MIN_TIP_EDGE_MODULES:g} module = {least:g} mm); use 0 for a sharp tip")
    r_t = brentq(f, lo, ra, xtol=1e-12)
    p, n_in = _flank_point_and_inward_normal(gear, r_t)
    return r_t, p + rho * n_in


def _centre_distance(spec: PairSpec, p1: GearGeometry, p2: GearGeometry, alpha: float
                     ) -> tuple[float, float]:
    """Centre distance and working pressure angle: the given distance, else the
    backlash-free one of the nominal shifts (thinning then shows up as backlash)."""
    z1, z2 = p1.teeth, p2.teeth
    a0 = spec.module_mm * (z1 + z2) / 2.0

    def tight_distance(x_sum: float) -> tuple[float, float] | None:
        """Centre distance and working pressure angle of a backlash-free mesh; None when
        the teeth are too thin for one at any distance (inv a_w < 0: backlash even with
        the base circles touching)."""
        inv_aw = involute(alpha) + 2.0 * math.tan(alpha) * x_sum / (z1 + z2)
        if inv_aw < 0.0:
            return None
        aw = inverse_involute(inv_aw)
        return a0 * math.cos(alpha) / math.cos(aw), aw

    if spec.center_distance_mm is None:
        x1, x2 = p1.profile_shift, p2.profile_shift
        tight = tight_distance(x1 + x2)
        if tight is None:
            x_min = -involute(alpha) * (z1 + z2) / (2.0 * math.tan(alpha))
            raise GeometryError(
                f"profile_shift {x1:g} (pinion) + {x2:g} (gear) = {x1 + x2:g}: teeth this "
                "thin mesh without backlash at no center distance; use shifts that sum to "
                f"at least {x_min:.3f}, or give pair.center_distance_mm")
        return tight
    a = spec.center_distance_mm
    tight = tight_distance(p1.generating_shift + p2.generating_shift)
    a_tight = tight[0] if tight is not None else a0 * math.cos(alpha)  # base circles touch
    if a < a_tight - 1e-9:
        raise GeometryError(
            f"center_distance_mm = {a:g} is smaller than {a_tight:.4f} mm, the "
            "distance at which these profile shifts mesh without backlash: the teeth "
            "would interfere; increase it or reduce the profile shifts")
    return a, math.acos(min(1.0, a0 * math.cos(alpha) / a))


def _line_of_action(p1: GearGeometry, p2: GearGeometry, a: float, alpha_w: float
                    ) -> LineOfAction:
    """The path of contact A..E on T1T2 (where the involutes end: at a tip rounding, if
    any), checked for interference at the base circles and below the form radii and for a
    contact ratio of at least 1."""
    rb1, rb2 = p1.base_radius_mm, p2.base_radius_mm
    length = a * math.sin(alpha_w)
    g_E = math.sqrt(p1.tip_form_radius_mm**2 - rb1**2)
    g_A = length - math.sqrt(p2.tip_form_radius_mm**2 - rb2**2)
    g_C = a * p1.teeth / (p1.teeth + p2.teeth) * math.sin(alpha_w)
    pb = p1.base_pitch_mm
    if g_A <= 0.0 or g_E >= length:
        raise GeometryError(
            "interference: the path of contact runs past a base-circle tangent point "
            f"(g_A = {g_A:.3f} mm, g_E = {g_E:.3f} mm, T1T2 = {length:.3f} mm); "
            "use more pinion teeth or a positive pinion profile_shift")
    # The involute must exist where contact happens: form radius below the contact radius.
    r_A1 = math.hypot(rb1, g_A)
    r_E2 = math.hypot(rb2, length - g_E)
    if p1.form_radius_mm > r_A1 + 1e-9:
        raise GeometryError(
            f"root interference on the pinion: contact starts at radius {r_A1:.3f} mm, "
            f"below its involute form radius {p1.form_radius_mm:.3f} mm; increase the "
            "pinion profile_shift or reduce the gear addendum")
    if p2.form_radius_mm > r_E2 + 1e-9:
        raise GeometryError(
            f"root interference on the gear: contact ends at gear radius {r_E2:.3f} mm, "
            f"below its involute form radius {p2.form_radius_mm:.3f} mm; increase the "
            "gear profile_shift or reduce the pinion addendum")
    eps = (g_E - g_A) / pb
    if eps < 1.0:
        raise GeometryError(
            f"contact ratio {eps:.3f} < 1: the pair loses contact between teeth; "
            "use more teeth, a smaller center distance or a larger addendum")
    return LineOfAction(length_T1T2_mm=length, g_A_mm=g_A, g_B_mm=g_E - pb, g_C_mm=g_C,
                        g_D_mm=g_A + pb, g_E_mm=g_E)


def transverse_section(spec: PairSpec) -> PairSpec:
    """The spur pair that is a helical pair's transverse section: module m_n / cos(beta),
    tan(alpha_t) = tan(alpha_n) / cos(beta), the rack's heights and the shifts the same in
    mm (their coefficients times cos(beta)), the tooth thinning (normal) over cos(beta).
    The rack's tip radius rho_fP, an ellipse in the transverse plane, is kept as the
    circle of the same height: the root fillet is approximate, the involute exact. Tip
    relief and tip rounding are taken in the transverse section. A spur pair is itself."""
    if spec.helix_angle_deg == 0.0:
        return spec
    if abs(spec.helix_angle_deg) > 45.0:
        raise GeometryError(f"helix_angle_deg = {spec.helix_angle_deg:g}: allowed -45 to 45")
    cos_b = math.cos(math.radians(spec.helix_angle_deg))
    alpha_t = math.atan(math.tan(math.radians(spec.pressure_angle_deg)) / cos_b)

    def section(gear: GearSpec) -> GearSpec:
        return replace(gear, profile_shift=gear.profile_shift * cos_b,
                       tooth_thinning_mm=gear.tooth_thinning_mm / cos_b)

    rack = spec.rack
    return replace(spec, module_mm=spec.module_mm / cos_b,
                   pressure_angle_deg=math.degrees(alpha_t), pinion=section(spec.pinion),
                   gear=section(spec.gear), helix_angle_deg=0.0,
                   rack=BasicRack(rack.addendum * cos_b, rack.dedendum * cos_b,
                                  rack.root_radius * cos_b))


def pair_geometry(spec: PairSpec) -> PairGeometry:
    """Derive the pair's working geometry and check that it can run (a helical pair's
    is its transverse section's, with the helix beside it)."""
    if spec.helix_angle_deg != 0.0:
        section = pair_geometry(transverse_section(spec))
        return replace(section, helix_angle_rad=math.radians(spec.helix_angle_deg),
                       normal_module_mm=spec.module_mm)
    if spec.module_mm <= 0:
        raise GeometryError(f"module_mm = {spec.module_mm}: must be > 0")
    if not 10.0 <= spec.pressure_angle_deg <= 35.0:
        raise GeometryError(
            f"pressure_angle_deg = {spec.pressure_angle_deg}: allowed 10 to 35 degrees")
    alpha = math.radians(spec.pressure_angle_deg)
    m = spec.module_mm
    p1 = _gear_geometry(spec.pinion, m, alpha, spec.rack, "pinion")
    p2 = _gear_geometry(spec.gear, m, alpha, spec.rack, "gear")
    z1, z2 = p1.teeth, p2.teeth
    a, alpha_w = _centre_distance(spec, p1, p2, alpha)
    rw1 = a * z1 / (z1 + z2)
    rw2 = a * z2 / (z1 + z2)
    # Backlash on the working circles (same circular pitch on both) from the thicknesses.
    pw = 2.0 * math.pi * rw1 / z1
    backlash = pw - p1.thickness_at(rw1) - p2.thickness_at(rw2)
    c1 = a - p1.tip_radius_mm - p2.root_radius_mm
    c2 = a - p2.tip_radius_mm - p1.root_radius_mm
    for name, c in (("pinion", c1), ("gear", c2)):
        if c <= 0.0:
            raise GeometryError(
                f"the {name} tip hits the mating root (tip clearance {c:.3f} mm): "
                "increase center_distance_mm or reduce the profile shifts")
    loa = _line_of_action(p1, p2, a, alpha_w)
    # tip relief, by default from the outer point of single contact (D on the pinion, B
    # on the gear) to the tip
    p1 = _with_tip_relief(p1, spec.pinion, float(np.hypot(p1.base_radius_mm, loa.g_D_mm)),
                          rw1, "pinion")
    p2 = _with_tip_relief(p2, spec.gear, float(np.hypot(
        p2.base_radius_mm, loa.length_T1T2_mm - loa.g_B_mm)), rw2, "gear")
    pb = p1.base_pitch_mm
    warnings = []
    for name, gg in (("pinion", p1), ("gear", p2)):
        if gg.tip_thickness_mm < 0.25 * m:
            warnings.append(f"{name} tip thickness {gg.tip_thickness_mm:.3f} mm is below "
                            f"0.25 m = {0.25 * m:.3f} mm")
    if not loa.g_A_mm <= loa.g_C_mm <= loa.g_E_mm:
        warnings.append("the pitch point lies outside the path of contact")
    return PairGeometry(
        pinion=p1, gear=p2, center_distance_mm=a, working_pressure_angle_rad=alpha_w,
        working_radius_pinion_mm=rw1, working_radius_gear_mm=rw2, line_of_action=loa,
        contact_ratio=(loa.g_E_mm - loa.g_A_mm) / pb,
        approach_ratio=(loa.g_C_mm - loa.g_A_mm) / pb,
        recess_ratio=(loa.g_E_mm - loa.g_C_mm) / pb,
        backlash_circumferential_mm=backlash, tip_clearance_pinion_mm=c1,
        tip_clearance_gear_mm=c2, warnings=tuple(warnings), normal_module_mm=m,
    )


# --------------------------------------------------------------------------------------
# Tooth outlines
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class OutlineCurve:
    """One piece of a gear outline, as a dense polyline in the gear's own frame.

    kind: "flank" (involute; the active part where split), "lower_flank" (involute below
    the split), "fillet", "root", "edge" (tip edge rounding), "tip", "side" (sector cut)
    or "rim".
    side: "ccw" or "cw": the side of the tooth centre line (of the sector for "side"),
    "" where none. The active flank is the "ccw" side on both gears of the pair.
    tooth: tooth index in the sector (0 = reference tooth), -1 where none.
    """

    kind: str
    side: str
    tooth: int
    points: np.ndarray  # (n, 2), ordered counter-clockwise around the outline


@dataclass(frozen=True)
class ToothProfile:
    """Half profile of one tooth on its counter-clockwise side, centre line on +x.

    Ordered from the root-space middle to the tip: root arc, fillet, lower (inactive)
    involute, active involute, tip half; consecutive pieces share their end points.
    """

    root: np.ndarray
    fillet: np.ndarray
    lower_involute: np.ndarray  # (0, 2) when the flank is not split
    involute: np.ndarray
    edge: np.ndarray  # tip edge rounding, involute end to tip circle; (0, 2) when sharp
    tip: np.ndarray


def _rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Counter-clockwise rotation of (n, 2) points about the origin."""
    c, s = math.cos(angle), math.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def _fillet_right(gear: GearGeometry, n_fillet: int) -> tuple[np.ndarray, float]:
    """The trochoid fillet of the right side, root bottom up to the involute start, in the
    frame whose tooth centre line is +y; and the roll angle of the root bottom.

    The fillet is the envelope of the tool tip circle: in the rack frame its centre
    follows the rack, the contact normal passes through the rolling point, and the
    point is taken on the circle beyond the centre as seen from that point. The tool's
    datum line is y = r + x_gen m and the tool tooth to the right (+u) of the gear tooth
    cuts its right flank and fillet."""
    m, alpha, r = gear.module_mm, gear.pressure_angle_rad, gear.reference_radius_mm
    rho = gear.rack.root_radius * m
    h_tool = gear.rack.dedendum * m
    y_c = r + gear.generating_shift * m - h_tool + rho
    u_c = math.pi * m / 4.0 + (h_tool - rho) * math.tan(alpha) + rho / math.cos(alpha)
    phi0 = u_c / r  # tool tip circle straight below the rolling point: root bottom
    phi1 = (u_c - (y_c - r) / math.tan(alpha)) / r  # contact normal reaches the flank
    pts = []
    for phi in np.linspace(phi0, phi1, n_fillet):
        cx, cy = u_c - r * phi, y_c
        dx, dy = cx - 0.0, cy - r
        d = math.hypot(dx, dy)
        if d > 0.0:
            wx, wy = cx + rho * dx / d, cy + rho * dy / d
        else:  # the tip circle's centre runs on the pitch line (generating shift = h_fP -
            wx, wy = cx, cy - rho  # rho_fP), here at the rolling point: the root bottom
        c, s = math.cos(phi), math.sin(phi)
        pts.append((c * wx + s * wy, -s * wx + c * wy))
    return np.array(pts), phi0


def _involute_right(gear: GearGeometry, n_involute: int, active_from_radius_mm: float | None
                    ) -> tuple[np.ndarray, int, float]:
    """The right side's involute from the form radius to the tip (form) radius, in the +y
    centre-line frame; how many of its first points lie below the split radius; and the
    half-thickness angle at its end (rad)."""
    m = gear.module_mm
    r_end = gear.tip_form_radius_mm or gear.tip_radius_mm
    r_split = gear.form_radius_mm
    if active_from_radius_mm is not None:
        r_split = min(max(active_from_radius_mm, gear.form_radius_mm), r_end)
    n_lower = 0
    if r_split > gear.form_radius_mm + 1e-6 * m:
        n_lower = max(4, int(round(n_involute * (r_split - gear.form_radius_mm)
                                   / (r_end - gear.form_radius_mm))))
    radii = np.concatenate([
        np.linspace(gear.form_radius_mm, r_split, n_lower + 1)[:-1] if n_lower else [],
        np.linspace(r_split, r_end, n_involute)])
    half = gear.half_thickness_angle(radii)
    return (np.column_stack([radii * np.sin(half), radii * np.cos(half)]), n_lower,
            float(half[-1]))


def _tip_edge_right(gear: GearGeometry, involute_end: np.ndarray, n_arc: int) -> np.ndarray:
    """The tip rounding's arc from the involute's end to the tip circle (empty when the
    tip is sharp), in the +y centre-line frame."""
    if gear.tip_edge_radius_mm <= 0.0:
        return np.empty((0, 2))
    _, centre = _tip_rounding(gear)
    start = involute_end - centre
    stop = centre / np.linalg.norm(centre) * gear.tip_radius_mm - centre
    a0, a1 = math.atan2(start[1], start[0]), math.atan2(stop[1], stop[0])
    angles = np.linspace(a0, a1, max(n_arc, 12))
    edge = centre[None, :] + gear.tip_edge_radius_mm * np.column_stack([np.cos(angles),
                                                                        np.sin(angles)])
    edge[0] = involute_end
    return edge


def tooth_half_profile(gear: GearGeometry, n_involute: int = 40, n_fillet: int = 24,
                       n_arc: int = 8, active_from_radius_mm: float | None = None
                       ) -> ToothProfile:
    """Counter-clockwise half profile of a tooth whose centre line is the +x axis.

    Built on the right side of a tooth whose centre line is +y (root, trochoid fillet,
    involute, tip rounding, tip), then turned. With ``active_from_radius_mm`` the involute
    is split there: ``involute`` is the part above (where contact happens),
    ``lower_involute`` the part between the form radius and the split (empty without a
    split).
    """
    m = gear.module_mm
    fillet_right, phi0 = _fillet_right(gear, n_fillet)
    inv_right, n_lower, half_tip = _involute_right(gear, n_involute, active_from_radius_mm)
    # Consistency: fillet end must coincide with the involute start.
    gap = float(np.hypot(*(fillet_right[-1] - inv_right[0])))
    if gap > 1e-6 * m:
        raise GeometryError(f"internal: fillet and involute do not meet (gap {gap:.2e} mm)")
    fillet_right[-1] = inv_right[0]
    edge_right = _tip_edge_right(gear, inv_right[-1], n_arc)
    if len(edge_right):
        half_tip = math.atan2(edge_right[-1, 0], edge_right[-1, 1])
    tip_angles = np.linspace(half_tip, 0.0, n_arc)
    tip_right = np.column_stack([gear.tip_radius_mm * np.sin(tip_angles),
                                 gear.tip_radius_mm * np.cos(tip_angles)])
    if len(edge_right):
        tip_right[0] = edge_right[-1]
    half_pitch = math.pi / gear.teeth
    if phi0 > half_pitch + 1e-12:
        raise GeometryError(
            f"the root fillets of adjacent teeth overlap ({gear.teeth} teeth): reduce "
            "rack root_radius or dedendum")
    root_angles = np.linspace(half_pitch, phi0, n_arc)
    root_right = np.column_stack([gear.root_radius_mm * np.sin(root_angles),
                                  gear.root_radius_mm * np.cos(root_angles)])
    root_right[-1] = fillet_right[0]

    # Turning the +y centre line to +x maps the right side to the clockwise side,
    # (x, y) -> (y, -x); mirrored about the centre line: (x, y) -> (y, x).
    def to_ccw_side(p: np.ndarray) -> np.ndarray:
        return np.column_stack([p[:, 1], p[:, 0]])

    lower = to_ccw_side(inv_right[:n_lower + 1]) if n_lower else np.empty((0, 2))
    return ToothProfile(root=to_ccw_side(root_right), fillet=to_ccw_side(fillet_right),
                        lower_involute=lower, involute=to_ccw_side(inv_right[n_lower:]),
                        edge=to_ccw_side(edge_right) if len(edge_right) else edge_right,
                        tip=to_ccw_side(tip_right))


def sector_outline(gear: GearGeometry, n_teeth: int, rim_radius_mm: float,
                   teeth_offset: int = 0, active_from_radius_mm: float | None = None,
                   **resolution: int) -> list[OutlineCurve]:
    """Closed outline of a sector of ``n_teeth`` teeth, counter-clockwise, own frame.

    The sector is cut radially in the middle of the root spaces and closed by an arc at
    ``rim_radius_mm`` (the rim/bore where the shaft connection is modelled). Tooth 0's
    centre line is +x; teeth are numbered ``teeth_offset .. teeth_offset + n_teeth - 1``
    counter-clockwise.
    """
    if n_teeth < 1:
        raise GeometryError(f"n_teeth = {n_teeth}: at least one tooth is needed")
    if n_teeth >= gear.teeth:
        raise GeometryError(f"n_teeth = {n_teeth}: a sector needs fewer teeth than the gear "
                            f"({gear.teeth}); whole gears are not supported")
    if not 0.0 < rim_radius_mm < gear.root_radius_mm - 0.5 * gear.module_mm:
        raise GeometryError(
            f"rim radius {rim_radius_mm:.3f} mm must lie between 0 and half a module below "
            f"the root radius {gear.root_radius_mm:.3f} mm")
    prof = tooth_half_profile(gear, active_from_radius_mm=active_from_radius_mm, **resolution)
    pitch = 2.0 * math.pi / gear.teeth
    curves: list[OutlineCurve] = []
    for k in range(teeth_offset, teeth_offset + n_teeth):
        curves.extend(_tooth_curves(prof, k, k * pitch))
    merged = _merge_tip_halves(curves)
    return merged + _sides_and_rim(merged[0].points[0], merged[-1].points[-1],
                                   gear.root_radius_mm, rim_radius_mm)


def _tooth_curves(prof: ToothProfile, tooth: int, rot_rad: float) -> list[OutlineCurve]:
    """One tooth's pieces counter-clockwise (increasing polar angle): the clockwise side
    from its root up, then the counter-clockwise side from its tip down; empty pieces
    (no split, no tip rounding) left out."""
    def mirror(p: np.ndarray) -> np.ndarray:
        return np.column_stack([p[:, 0], -p[:, 1]])

    cw_side = [("root", mirror(prof.root)), ("fillet", mirror(prof.fillet)),
               ("lower_flank", mirror(prof.lower_involute)),
               ("flank", mirror(prof.involute)), ("edge", mirror(prof.edge)),
               ("tip", mirror(prof.tip))]
    ccw_side = [("tip", prof.tip[::-1]), ("edge", prof.edge[::-1]),
                ("flank", prof.involute[::-1]),
                ("lower_flank", prof.lower_involute[::-1]),
                ("fillet", prof.fillet[::-1]), ("root", prof.root[::-1])]
    return ([OutlineCurve(kind, "cw", tooth, _rotate(pts, rot_rad))
             for kind, pts in cw_side if len(pts)]
            + [OutlineCurve(kind, "ccw", tooth, _rotate(pts, rot_rad))
               for kind, pts in ccw_side if len(pts)])


def _merge_tip_halves(curves: list[OutlineCurve]) -> list[OutlineCurve]:
    """The two half tip arcs of each tooth as one curve."""
    merged: list[OutlineCurve] = []
    for c in curves:
        if (merged and c.kind == "tip" and merged[-1].kind == "tip"
                and merged[-1].tooth == c.tooth):
            merged[-1] = OutlineCurve("tip", "", c.tooth,
                                      np.vstack([merged[-1].points, c.points[1:]]))
        else:
            merged.append(c)
    return merged


def _sides_and_rim(start: np.ndarray, end: np.ndarray, r_root: float, rim_radius_mm: float
                   ) -> list[OutlineCurve]:
    """The radial cuts from the teeth's ends (``end`` of the last tooth, ``start`` of the
    first) to the rim, and the rim arc between them, closing the outline."""
    a_start = math.atan2(start[1], start[0])
    a_end = math.atan2(end[1], end[0])
    if a_end < a_start:
        a_end += 2.0 * math.pi
    side_end = np.array([[r_root * math.cos(a_end), r_root * math.sin(a_end)],
                         [rim_radius_mm * math.cos(a_end), rim_radius_mm * math.sin(a_end)]])
    side_start = np.array([[rim_radius_mm * math.cos(a_start),
                            rim_radius_mm * math.sin(a_start)],
                           [r_root * math.cos(a_start), r_root * math.sin(a_start)]])
    side_end[0] = end
    side_start[-1] = start
    n_rim = max(8, int(math.degrees(a_end - a_start) / 2) + 2)
    rim_angles = np.linspace(a_end, a_start, n_rim)
    rim = np.column_stack([rim_radius_mm * np.cos(rim_angles),
                           rim_radius_mm * np.sin(rim_angles)])
    return [OutlineCurve("side", "ccw", -1, side_end), OutlineCurve("rim", "", -1, rim),
            OutlineCurve("side", "cw", -1, side_start)]


def place(points: np.ndarray, angle_rad: float, center: tuple[float, float]) -> np.ndarray:
    """Rotate points counter-clockwise by angle about the origin, then move to center."""
    return _rotate(points, angle_rad) + np.asarray(center, dtype=float)[None, :]


def mesh_angles(pair: PairGeometry, pinion_roll_rad: float = 0.0) -> tuple[float, float]:
    """Rotation of the pinion and gear outlines (own frames, tooth 0 on +x) for a roll angle.

    At roll 0 the reference teeth's active (counter-clockwise side) flanks touch at the
    pitch point C: pinion tooth 0 is turned clockwise by its half thickness angle at the
    working circle; gear tooth 0 points at the pinion, turned so that its
    counter-clockwise flank, which faces -y there, passes through C.
    """
    psi_w1 = float(pair.pinion.half_thickness_angle(pair.working_radius_pinion_mm))
    psi_w2 = float(pair.gear.half_thickness_angle(pair.working_radius_gear_mm))
    pinion_angle = -psi_w1 + pinion_roll_rad
    gear_angle = math.pi - psi_w2 + pair.gear_angle_for(pinion_roll_rad)
    return pinion_angle, gear_angle


def active_start_radius(pair: PairGeometry, which: str, margin_mm: float = 0.0) -> float:
    """Radius on ``which`` ("pinion"/"gear") where contact starts, lowered by an arc margin.

    The margin is measured along the involute (arc length s = g^2 / (2 r_b)), so the fine
    mesh band reaches past the path of contact by about ``margin_mm`` on the flank.
    """
    loa = pair.line_of_action
    if which == "pinion":
        gear, g_low = pair.pinion, loa.g_A_mm
    elif which == "gear":
        gear, g_low = pair.gear, loa.length_T1T2_mm - loa.g_E_mm
    else:
        raise ValueError(f"which must be 'pinion' or 'gear', got {which!r}")
    rb = gear.base_radius_mm
    g_form = math.sqrt(max(gear.form_radius_mm**2 - rb**2, 0.0))
    g_start = math.sqrt(max(g_low**2 - 2.0 * rb * margin_mm, g_form**2))
    return math.hypot(rb, g_start)


# --------------------------------------------------------------------------------------
# Points on polylines (the worn surfaces the wear and the re-mesh work on)
# --------------------------------------------------------------------------------------

def _nearest_all(points: np.ndarray, polyline: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """nearest_segment by measuring every segment."""
    a = polyline[:-1]
    ab = polyline[1:] - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pij,ij->pi", rel, ab) / ab2[None, :], 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(points[:, None, :] - proj, axis=2)
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    return k, t[rows, k], dist[rows, k]


NEAREST_SAMPLES = 12  # the samples whose segments nearest_segment measures first


def _segment_samples(polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Points along every segment at most the median segment length apart (each end
    too), the segment of each, and that spacing."""
    d = np.hypot(*np.diff(polyline, axis=0).T)
    spacing = float(np.median(d)) if d.size else 0.0
    parts = np.maximum(1, np.ceil(d / max(spacing, 1e-300) - 1e-9).astype(np.int64))
    owner = np.repeat(np.arange(d.size), parts + 1)
    start = np.repeat(np.cumsum(parts + 1) - (parts + 1), parts + 1)
    t = (np.arange(owner.size) - start) / np.repeat(parts, parts + 1)
    a = polyline[owner]
    return a + t[:, None] * (polyline[owner + 1] - a), owner, spacing


def nearest_segment(points: np.ndarray, polyline: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point of each point on a polyline: (segment index, parameter 0..1 along
    it, distance; of equally near segments the first).

    Exact, by candidates: every segment is sampled at most a spacing h apart (the median
    segment length, ends included) and the segments of the NEAREST_SAMPLES samples
    nearest the point (a KD-tree's) are measured. Any other segment has all its samples
    at least R (the farthest of those) away, and its pieces between samples are no longer
    than h, so none of its points is nearer than sqrt(R^2 - h^2 / 4); where the best
    candidate is nearer than that it is the nearest segment, elsewhere every segment is
    measured."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    n_seg = len(polyline) - 1
    if n_seg <= NEAREST_SAMPLES or len(points) < 8:
        return _nearest_all(points, polyline)
    from scipy.spatial import cKDTree

    samples, owner, spacing = _segment_samples(polyline)
    dist_s, near = cKDTree(samples).query(points, k=NEAREST_SAMPLES)
    cand = np.sort(owner[near], axis=1)
    a = polyline[cand]
    ab = polyline[cand + 1] - a
    rel = points[:, None, :] - a
    t = np.clip(np.einsum("pij,pij->pi", rel, ab) / np.einsum("pij,pij->pi", ab, ab), 0.0, 1.0)
    proj = a + t[..., None] * ab  # as _nearest_all, so that ties fall the same way
    dist = np.linalg.norm(points[:, None, :] - proj, axis=2)
    best = np.argmin(dist, axis=1)  # sorted candidates: the first of equals
    rows = np.arange(len(points))
    out_k, out_t, out_d = cand[rows, best], t[rows, best], dist[rows, best]
    rest = np.flatnonzero(dist_s[:, -1] ** 2 - 0.25 * spacing ** 2
                          <= out_d ** 2 * (1.0 + 1e-12))
    if rest.size:
        out_k[rest], out_t[rest], out_d[rest] = _nearest_all(points[rest], polyline)
    return out_k, out_t, out_d


def project_on_polyline(points: np.ndarray, polyline: np.ndarray,
                        arc_reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point of each point on a polyline: (arc coordinate, distance).

    The arc coordinate uses ``arc_reference`` (the undeformed arc length of the
    polyline's vertices), so a deformed polyline maps back to material coordinates.
    """
    k, t, dist = nearest_segment(points, polyline)
    seg_len_ref = np.diff(arc_reference)
    return arc_reference[k] + t * seg_len_ref[k], dist
