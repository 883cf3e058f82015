"""VDI 2736 wear of the pinion and gear flanks: local wear along the path of contact, mean wear.

Local wear (seed eqs. 7-10, VDI 2736-2), body i = 1 (pinion) or 2 (gear):
    W_i(g) = F_n / b * N_Li * zeta_i(g) * k_wi,   F_n = 2 T_1 / (d_w1 cos alpha_wt),
    zeta_1(g) = (1 + z1/z2) |g - g_C| / g,            N_L1 = the case's cycles,
    zeta_2(g) = (1 + z2/z1) |g - g_C| / (T1T2 - g),   N_L2 = N_L1 z1/z2,
with g the distance from T1 on the line of action (T1T2 = a sin alpha_w): g and T1T2 - g
are the two flanks' curvature radii at the contact point. zeta_i = |v1 - v2| / v_i, the
sliding speed over the speed at which the contact moves over flank i: the band of
half-width a passes a point of flank i sliding 2a zeta_i over the other flank.
The seed (and VDI's local formula) lets one tooth pair carry F_n along the whole path;
``wear_shared_mm`` applies rigid load sharing instead (half the load where two pairs
are in contact), which is what the mean wear with Ohlendorf's degree of tooth loss H_V
assumes:
    W_m1 = T_1 2 pi N_L1 H_V k_w1 / (b z1 l_Fl1),
    H_V = pi (u + 1) / (z1 u) (1 - eps_a + eps_1^2 + eps_2^2)   (= pi (1/z1 + 1/z2) (...)).
The gear's mean wear is the same relation with the gear's own torque, teeth, load cycles
and active flank length, W_m2 = T_2 2 pi N_L2 H_V k_w2 / (b z2 l_Fl2), T_2 = T_1 z2/z1.
Why: over one pass the contact moves along the line at w1 r_b1 = w2 r_b2, and flank i's
arc length grows by ds_1 = g dg / r_b1, ds_2 = (T1T2 - g) dg / r_b2, so
zeta_i ds_i = (w1 + w2) |g - g_C| dg / (w_i r_bi) is the same for both flanks; the
flank integrals of the local wear are then in the ratio N_L2 k_w2 / (N_L1 k_w1), and
T_2 N_L2 = T_1 N_L1 turns W_m2 l_Fl2 = (z1 k_w2)/(z2 k_w1) W_m1 l_Fl1 into the form above.
The flank average of ``wear_shared_mm`` over each active flank (arc length l_Fl of the
involute between its ends of contact) equals its W_m exactly; the tests check both.

Symmetry: for z1 = z2, g_C = T1T2/2 and zeta_2(g) = zeta_1(T1T2 - g) = zeta_1(2 g_C - g)
exactly, whatever the shifts: with equal k_w the gear flank point at radius r wears as
the pinion flank point at radius r. The profiles over A..E are mirror images about C
(load sharing, flank lengths and W_m included) only when the path is symmetric about C
(g_A + g_E = T1T2: equal tip form radii).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ..gear.geometry import PairGeometry, pair_geometry, tooth_loss_degree
from ..inputs.case import Case
from ..inputs.wear_law import WearLaw
from ..model.positions import hertz_peak_pressure_MPa

BODIES = ("pinion", "gear")


@dataclass(frozen=True)
class VdiResult:
    """VDI 2736 wear of one body's active flank (the pinion's unless ``body`` is "gear")."""

    normal_force_N: float
    face_width_mm: float
    cycles: float  # N_L of this body: the case's cycles (pinion), N z1/z2 (gear)
    wear_coefficient_mm3_per_Nmm: float
    tooth_loss_degree: float  # H_V
    flank_length_mm: float  # l_Fl: involute arc length of this body's active flank
    mean_wear_mm: float  # W_m
    profile: pd.DataFrame  # one row per point along the path of contact, g increasing
    body: str = "pinion"

    def wear_at_g(self, g_mm: np.ndarray | float) -> np.ndarray:
        """Seed local wear (one pair carrying F_n) at distances g from T1 (interpolated)."""
        prof = self.profile
        return np.interp(np.asarray(g_mm, dtype=float), prof["g_mm"], prof["wear_mm"],
                         left=np.nan, right=np.nan)


def _check_body(body: str) -> None:
    if body not in BODIES:
        raise ValueError(f"body must be 'pinion' or 'gear', got {body!r}")


def specific_sliding_pinion(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """zeta_1 = v_g / v_t1 on the pinion flank: sliding speed over the flank's own speed."""
    g = np.asarray(g_mm, dtype=float)
    ratio = geo.pinion.teeth / geo.gear.teeth
    return (1.0 + ratio) * np.abs(g - geo.line_of_action.g_C_mm) / g


def specific_sliding_gear(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """zeta_2 = v_g / v_t2 on the gear flank, at the contact point g from T1."""
    g = np.asarray(g_mm, dtype=float)
    loa = geo.line_of_action
    ratio = geo.gear.teeth / geo.pinion.teeth
    return (1.0 + ratio) * np.abs(g - loa.g_C_mm) / (loa.length_T1T2_mm - g)


def specific_sliding(geo: PairGeometry, g_mm: np.ndarray | float,
                     body: str = "pinion") -> np.ndarray:
    """zeta of the pinion or gear flank at the contact point g (see the module docstring)."""
    _check_body(body)
    if body == "gear":
        return specific_sliding_gear(geo, g_mm)
    return specific_sliding_pinion(geo, g_mm)


def slide_per_passage_mm(geo: PairGeometry, g_mm: np.ndarray | float, half_width_mm: float,
                         body: str = "pinion") -> np.ndarray:
    """How far a point of the body's flank slides over the other flank while a contact band
    of half-width a, centred at g, passes it (rigid kinematics): 2 a zeta_body(g).

    The band passes a point of flank i in 2a / v_i, sliding at |v1 - v2| all the while.
    At the same g the gear point slides zeta_2/zeta_1 = (z2/z1) g / (T1T2 - g) times as
    far as the pinion point: each flank's own speed sets how long the band stays on it.
    """
    return 2.0 * half_width_mm * specific_sliding(geo, g_mm, body)


def load_share_rigid(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """Share of F_n on one tooth pair for rigid teeth: 1 in single contact, else 1/2."""
    g = np.asarray(g_mm, dtype=float)
    loa = geo.line_of_action
    single = (g >= loa.g_B_mm - 1e-12) & (g <= loa.g_D_mm + 1e-12)
    return np.where(single, 1.0, 0.5)


def normal_force_N(geo: PairGeometry, torque_Nm: float) -> float:
    """F_n = 2 T / (d_w1 cos alpha_wt) = T / r_b1 (the same force on both flanks)."""
    return 2.0 * torque_Nm * 1000.0 / (
        2.0 * geo.working_radius_pinion_mm * math.cos(geo.working_pressure_angle_rad))


def flank_arc_length_mm(geo: PairGeometry, g_mm: np.ndarray | float,
                        body: str = "pinion") -> np.ndarray:
    """Involute arc length on the body's flank from its lowest point of contact to the
    point met at g: for the pinion from its point at A, (g^2 - g_A^2) / (2 r_b1); for the
    gear from its point at E, (rho_2^2 - rho_2E^2) / (2 r_b2) with rho_2 = T1T2 - g."""
    _check_body(body)
    g = np.asarray(g_mm, dtype=float)
    loa = geo.line_of_action
    if body == "gear":
        rho, rho_low = loa.length_T1T2_mm - g, loa.length_T1T2_mm - loa.g_E_mm
        return (rho**2 - rho_low**2) / (2.0 * geo.gear.base_radius_mm)
    return (g**2 - loa.g_A_mm**2) / (2.0 * geo.pinion.base_radius_mm)


def flank_length_mm(geo: PairGeometry, body: str = "pinion") -> float:
    """Involute arc length of the body's active flank: the pinion's from A to E,
    (g_E^2 - g_A^2)/(2 r_b1); the gear's from E to A, the same with distances from T2."""
    loa = geo.line_of_action
    top = loa.g_A_mm if body == "gear" else loa.g_E_mm
    return float(flank_arc_length_mm(geo, top, body))


def mean_wear_mm(torque_Nmm: float, cycles: float, tooth_loss_degree: float,
                 wear_coefficient_mm3_per_Nmm: float, face_width_mm: float, teeth: int,
                 flank_length_mm: float) -> float:
    """VDI 2736-2's mean wear of one body: T 2 pi N_L H_V k_w / (b z l_Fl)."""
    return (torque_Nmm * 2.0 * math.pi * cycles * tooth_loss_degree
            * wear_coefficient_mm3_per_Nmm / (face_width_mm * teeth * flank_length_mm))


def vdi_wear(case: Case, n_points: int = 201, geo: PairGeometry | None = None,
             body: str = "pinion", depth_law: bool = True) -> VdiResult:
    """Local and mean wear of the pinion's (or the gear's) flank over the case's cycles.

    Points are spaced evenly from A to E and include B, C and D exactly; the gear's rows
    are the same points of the line, with the gear flank's radius and arc length.
    The gear needs a wear coefficient (InputError naming the key otherwise). The case's
    wear law applies as in a run (``_with_law``); ``depth_law`` False leaves out its depth
    part (the per-cycle rates a life is taken from).
    """
    _check_body(body)
    if n_points < 5:
        raise ValueError("n_points must be at least 5")
    geo = geo or pair_geometry(case.pair)
    loa = geo.line_of_action
    g = np.linspace(loa.g_A_mm, loa.g_E_mm, n_points)
    g = np.unique(np.concatenate([g, [loa.g_B_mm, loa.g_C_mm, loa.g_D_mm]]))
    fn = normal_force_N(geo, case.torque_Nm)
    z1, z2 = geo.pinion.teeth, geo.gear.teeth
    n_l1 = case.load_cycles("vdi")
    if body == "gear":
        kw = case.gear_material.wear_coefficient_mm3_per_Nmm
        cycles, torque_Nmm, teeth = n_l1 * z1 / z2, case.torque_Nmm * z2 / z1, z2
        radius = geo.gear_radius_at(g)
    else:
        kw = case.pinion_material.wear_coefficient_mm3_per_Nmm
        cycles, torque_Nmm, teeth = n_l1, case.torque_Nmm, z1
        radius = geo.pinion_radius_at(g)
    b = case.face_width_mm
    zeta = specific_sliding(geo, g, body)
    share = load_share_rigid(geo, g)
    wear = fn / b * cycles * zeta * kw
    profile = pd.DataFrame({
        "g_mm": g,
        "radius_mm": radius,
        "arc_length_mm": flank_arc_length_mm(geo, g, body),
        "zeta": zeta,
        "load_share": share,
        "wear_mm": wear,
        "wear_shared_mm": wear * share,
    })
    hv = tooth_loss_degree(geo)
    lfl = flank_length_mm(geo, body)
    wm = mean_wear_mm(torque_Nmm, cycles, hv, kw, b, teeth, lfl)
    result = VdiResult(normal_force_N=fn, face_width_mm=b, cycles=cycles,
                       wear_coefficient_mm3_per_Nmm=kw, tooth_loss_degree=hv,
                       flank_length_mm=lfl, mean_wear_mm=wm, profile=profile, body=body)
    law = case.wear.law
    return result if law.is_constant else _with_law(result, case, geo, law, depth_law)


def _with_law(result: VdiResult, case: Case, geo: PairGeometry, law: WearLaw,
              depth_law: bool) -> VdiResult:
    """VDI 2736's wear with the case's wear law, so that a run and its VDI line share
    the effective k_w: each point's k_w times the pressure factor its Hertz band
    averages to (peak p0 for F_n, sqrt(share) p0 for the shared load), then the depth
    law (dh/dN = f_h(h) r, exact for a constant rate). W_m takes the flank mean's
    change with the pressure factor, then the depth law (applied to the mean: G^-1 of
    the mean, not the mean of G^-1 along the flank)."""
    prof = result.profile
    p0 = np.array([hertz_peak_pressure_MPa(case, geo, g) for g in prof["g_mm"]])
    share = prof["load_share"].to_numpy()
    full = prof["wear_mm"].to_numpy() * law.band_factor(p0)
    shared = prof["wear_shared_mm"].to_numpy() * law.band_factor(np.sqrt(share) * p0)
    s = prof["arc_length_mm"].to_numpy()
    ratio = (np.trapezoid(shared, s) / np.trapezoid(prof["wear_shared_mm"].to_numpy(), s))
    mean = result.mean_wear_mm * ratio
    if depth_law:
        full, shared, mean = law.depth_after(full), law.depth_after(shared), float(
            law.depth_after(mean))
    profile = prof.assign(wear_mm=full, wear_shared_mm=shared)
    return replace(result, profile=profile, mean_wear_mm=float(mean))


def flank_average(result: VdiResult, column: str = "wear_shared_mm") -> float:
    """Mean of a wear column over the active flank's arc length (trapezoidal rule).

    The shared wear jumps at B and D; B, C and D are sample points, and a segment whose
    ends have different shares lies in double contact, so it is integrated at share 1/2
    to keep the rule second-order accurate. (The gear's arc length falls as g grows:
    the sum and the length change sign together.)
    """
    prof = result.profile
    s = prof["arc_length_mm"].to_numpy()
    if column == "wear_shared_mm":
        share = prof["load_share"].to_numpy()
        wear = prof["wear_mm"].to_numpy()
        seg_share = np.minimum(share[:-1], share[1:])
        w0, w1 = wear[:-1] * seg_share, wear[1:] * seg_share
    else:
        w = prof[column].to_numpy()
        w0, w1 = w[:-1], w[1:]
    return float(np.sum(0.5 * (w0 + w1) * np.diff(s)) / (s[-1] - s[0]))


def profiles_table(results: list[VdiResult]) -> pd.DataFrame:
    """The profiles of one or both flanks as one table, a ``body`` column first (one
    layout whether the gear wears or not: readers select rows by body)."""
    return pd.concat([r.profile.assign(body=r.body)[["body", *r.profile.columns]]
                      for r in results], ignore_index=True)
