"""ISO 6336-1's tooth stiffness of spur gears (method B): what a pass's measured mesh
stiffness is set against.

The single-pair stiffness c' and the mesh stiffness c_gamma_alpha (its mean over the
path of contact) per mm of face width, N/(mm um), for solid steel gears from the
standard's empirical formula:

    1 / c'_th = q' = C1 + C2 / z_n1 + C3 / z_n2 + C4 x1 + C5 x1 / z_n1
                     + C6 x2 + C7 x2 / z_n2 + C8 x1^2 + C9 x2^2
    c' = c'_th C_M C_R C_B cos(beta),  C_M = 0.8 (theoretical to measured), C_R = 1 (solid
    gear bodies), C_B = (1 + 0.5 (1.2 - h_fP / m)) (1 - 0.02 (20 deg - alpha_n)),
    times (F_t K_A / b / 100)^0.25 when F_t K_A / b < 100 N/mm (lightly loaded teeth are
    softer; K_A = 1 here, F_t at the reference circle)
    c_gamma_alpha = c' (0.75 epsilon_alpha + 0.25)

(ISO 6336-1:2019, 9.3 and 9.4; the coefficients C1..C9 are its Table 9). The standard
is for steel (E = 206,000 MPa); for other materials it scales the stiffness by E, which
:func:`iso_stiffness` does with the pair's equivalent modulus 2 E1 E2 / (E1 + E2). It is
an empirical fit: a finite-element model of a thin-rimmed sector is not expected to
match it closer than some tens of per cent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..gear.geometry import PairGeometry
from ..inputs.case import Case

Q_COEFFICIENTS = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188,
                  0.00529, 0.00182)
STEEL_MODULUS_MPA = 206000.0
C_M = 0.8  # theoretical against measured stiffness
LOW_LOAD_N_PER_MM = 100.0  # below this tangential load per face width c' is reduced


@dataclass(frozen=True)
class IsoStiffness:
    """ISO 6336-1's single-pair and mesh stiffness of a pair, N/(mm um)."""

    single_pair: float  # c'
    mesh: float  # c_gamma_alpha
    modulus_factor: float  # E_eq / 206,000 MPa, already applied
    load_factor: float  # (F_t / b / 100 N/mm)^0.25 below 100 N/mm, else 1; applied


def iso_stiffness(case: Case, geo: PairGeometry) -> IsoStiffness:
    """c' and c_gamma_alpha of the case's pair, scaled by E: for a helical pair with the
    virtual numbers of teeth z_n = z / (cos^2(beta_b) cos(beta)), the normal shifts,
    rack and pressure angle, and c' times cos(beta) (ISO 6336-1, up to 30 degrees)."""
    beta = geo.helix_angle_rad
    cos_b = math.cos(beta)
    virtual = 1.0 / (math.cos(geo.base_helix_angle_rad) ** 2 * cos_b)
    z1, z2 = geo.pinion.teeth * virtual, geo.gear.teeth * virtual
    x1, x2 = geo.pinion.profile_shift / cos_b, geo.gear.profile_shift / cos_b
    c = Q_COEFFICIENTS
    q = (c[0] + c[1] / z1 + c[2] / z2 + c[3] * x1 + c[4] * x1 / z1 + c[5] * x2
         + c[6] * x2 / z2 + c[7] * x1**2 + c[8] * x2**2)
    alpha_deg = math.degrees(math.atan(math.tan(geo.pinion.pressure_angle_rad) * cos_b))
    c_b = ((1.0 + 0.5 * (1.2 - geo.pinion.rack.dedendum / cos_b))
           * (1.0 - 0.02 * (20.0 - alpha_deg)))
    e1 = case.pinion_material.youngs_modulus_MPa
    e2 = case.gear_material.youngs_modulus_MPa
    factor = 2.0 * e1 * e2 / (e1 + e2) / STEEL_MODULUS_MPA
    line_load = case.torque_Nmm / geo.pinion.reference_radius_mm / case.face_width_mm
    load = min(1.0, line_load / LOW_LOAD_N_PER_MM) ** 0.25
    single = (1.0 / q) * C_M * c_b * factor * load * cos_b  # C_R = 1
    return IsoStiffness(single, single * (0.75 * geo.contact_ratio + 0.25), factor, load)


def face_load_factor(misalignment_um: float, stiffness_N_per_mm_um: float,
                     load_N_per_mm: float) -> float:
    """ISO 6336-1's K_Hbeta from the effective misalignment F_betay (um), the mesh
    stiffness per face width c_gammabeta (N/(mm um)) and the mean load per face width
    F_m/b (N/mm): 1 + F_betay c / (2 F_m/b) while the whole face carries (up to 2), else
    sqrt(2 F_betay c / (F_m/b)) (the load reaches only part of the face). For springs
    along the face with a linear gap this is exact: a linear load, or a triangle on part
    of the face."""
    ratio = misalignment_um * stiffness_N_per_mm_um / load_N_per_mm
    linear = 1.0 + 0.5 * ratio
    return linear if linear <= 2.0 else math.sqrt(2.0 * ratio)


# c_gammabeta over c_gammaalpha (ISO 6336-1: the face's mesh stiffness)
FACE_STIFFNESS_RATIO = 0.85


__all__ = ["FACE_STIFFNESS_RATIO", "IsoStiffness", "Q_COEFFICIENTS", "face_load_factor",
           "iso_stiffness"]
