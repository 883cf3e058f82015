"""VDI 2736 wear of the pinion flank: local wear along the path of contact and mean wear.

Local wear (seed eqs. 7-10, VDI 2736-2):
    W(g) = F_n / b * N_L * zeta_1(g) * k_w,   F_n = 2 T / (d_w1 cos alpha_wt),
    zeta_1(g) = (1 + z1/z2) |g - g_C| / g      (g: distance from T1 = flank curvature radius)
The seed (and VDI's local formula) lets one tooth pair carry F_n along the whole path;
``wear_shared_mm`` applies rigid load sharing instead (half the load where two pairs
are in contact), which is what the mean wear with Ohlendorf's degree of tooth loss H_V
assumes:
    W_m = T 2 pi N_L H_V k_w / (b z1 l_Fl),
    H_V = pi (u + 1) / (z1 u) (1 - eps_a + eps_1^2 + eps_2^2).
The flank average of ``wear_shared_mm`` over the active flank (arc length l_Fl of the
involute from A to E) equals W_m exactly; the tests check it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .case import Case
from .geometry import PairGeometry, pair_geometry


@dataclass(frozen=True)
class VdiResult:
    """VDI 2736 wear of the pinion's active flank."""

    normal_force_N: float
    face_width_mm: float
    cycles: int
    wear_coefficient_mm3_per_Nmm: float
    tooth_loss_degree: float  # H_V
    flank_length_mm: float  # l_Fl: involute arc length from A to E
    mean_wear_mm: float  # W_m
    profile: pd.DataFrame  # one row per point along the path of contact

    def wear_at_g(self, g_mm: np.ndarray | float) -> np.ndarray:
        """Seed local wear (one pair carrying F_n) at distances g from T1 (interpolated)."""
        prof = self.profile
        return np.interp(np.asarray(g_mm, dtype=float), prof["g_mm"], prof["wear_mm"],
                         left=np.nan, right=np.nan)


def specific_sliding_pinion(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """zeta_1 = v_g / v_t1 on the pinion flank: sliding speed over the flank's own speed."""
    g = np.asarray(g_mm, dtype=float)
    ratio = geo.pinion.teeth / geo.gear.teeth
    return (1.0 + ratio) * np.abs(g - geo.line_of_action.g_C_mm) / g


def load_share_rigid(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """Share of F_n on one tooth pair for rigid teeth: 1 in single contact, else 1/2."""
    g = np.asarray(g_mm, dtype=float)
    loa = geo.line_of_action
    single = (g >= loa.g_B_mm - 1e-12) & (g <= loa.g_D_mm + 1e-12)
    return np.where(single, 1.0, 0.5)


def normal_force_N(geo: PairGeometry, torque_Nm: float) -> float:
    """F_n = 2 T / (d_w1 cos alpha_wt) = T / r_b1."""
    return 2.0 * torque_Nm * 1000.0 / (
        2.0 * geo.working_radius_pinion_mm * math.cos(geo.working_pressure_angle_rad))


def tooth_loss_degree(geo: PairGeometry) -> float:
    """Ohlendorf's H_V for a spur gear (cos beta_b = 1)."""
    u = geo.gear.teeth / geo.pinion.teeth
    e1, e2 = geo.approach_ratio, geo.recess_ratio
    return math.pi * (u + 1.0) / (geo.pinion.teeth * u) * (
        1.0 - geo.contact_ratio + e1**2 + e2**2)


def flank_length_mm(geo: PairGeometry) -> float:
    """Involute arc length of the pinion's active flank (A to E): (g_E^2 - g_A^2)/(2 r_b1)."""
    loa = geo.line_of_action
    return (loa.g_E_mm**2 - loa.g_A_mm**2) / (2.0 * geo.pinion.base_radius_mm)


def flank_arc_length_mm(geo: PairGeometry, g_mm: np.ndarray | float) -> np.ndarray:
    """Involute arc length on the pinion flank from the point at A to the point at g."""
    g = np.asarray(g_mm, dtype=float)
    return (g**2 - geo.line_of_action.g_A_mm**2) / (2.0 * geo.pinion.base_radius_mm)


def vdi_wear(case: Case, n_points: int = 201, geo: PairGeometry | None = None) -> VdiResult:
    """Local and mean wear of the pinion flank over the case's load cycles.

    Points are spaced evenly from A to E and include B, C and D exactly.
    """
    if n_points < 5:
        raise ValueError("n_points must be at least 5")
    geo = geo or pair_geometry(case.pair)
    loa = geo.line_of_action
    g = np.linspace(loa.g_A_mm, loa.g_E_mm, n_points)
    g = np.unique(np.concatenate([g, [loa.g_B_mm, loa.g_C_mm, loa.g_D_mm]]))
    fn = normal_force_N(geo, case.torque_Nm)
    kw = case.pinion_material.wear_coefficient_mm3_per_Nmm
    b = case.face_width_mm
    zeta = specific_sliding_pinion(geo, g)
    share = load_share_rigid(geo, g)
    wear = fn / b * case.cycles * zeta * kw
    profile = pd.DataFrame({
        "g_mm": g,
        "radius_mm": geo.pinion_radius_at(g),
        "arc_length_mm": flank_arc_length_mm(geo, g),
        "zeta": zeta,
        "load_share": share,
        "wear_mm": wear,
        "wear_shared_mm": wear * share,
    })
    hv = tooth_loss_degree(geo)
    lfl = flank_length_mm(geo)
    wm = (case.torque_Nmm * 2.0 * math.pi * case.cycles * hv * kw
          / (b * geo.pinion.teeth * lfl))
    return VdiResult(normal_force_N=fn, face_width_mm=b, cycles=case.cycles,
                     wear_coefficient_mm3_per_Nmm=kw, tooth_loss_degree=hv,
                     flank_length_mm=lfl, mean_wear_mm=wm, profile=profile)


def flank_average(result: VdiResult, column: str = "wear_shared_mm") -> float:
    """Mean of a wear column over the active flank's arc length (trapezoidal rule).

    The shared wear jumps at B and D; B, C and D are sample points, and a segment whose
    ends have different shares lies in double contact, so it is integrated at share 1/2
    to keep the rule second-order accurate.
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
