"""The run-in across the face: how the wear evens a misaligned or crowned pair's load,
and what the uneven load costs in life (`gearwear face --run-in`).

The transverse life of the even face (`gearwear life` of the case without misalignment
and crowning) gives, update by update, the wear the face's mean load makes at each
point of the path (cycles/wear_NNN.csv, pinion and a wearing gear at the g of their
contact). A section across the face carries w_j instead of the mean w_m; under
Archard's law with a constant k_w the wear a flank point takes in one engagement is
k_w times the load per unit length times the slip per unit of band travel (the band's
width drops out), so the section wears the mean wear times w_j / w_m at that point of
the path, and the difference from the mean opens its gap: the gap correction. The
sections' loads are found again (engines/face.py, on the unworn mesh's torque curves:
the wear changes the gap much more than the stiffness) in sub-steps small against the
gap that makes the load uneven, each integrated as a linear spring's exponential evening
(exact for linear springs whatever the step), so the load moves as the wear evens it;
coupled sections (engines/face_coupling.py) keep their coupling in every sub-step. What
this leaves out: the wear's effect on the tooth's stiffness, and the pressure law of a
k_w that changes with pressure (refused).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..common.errors import InputError
from ..engines.face import FacePoints, FacePosition, face_torques
from ..engines.helical import one_pair_model
from ..inputs.case import Case
from .life import first_crossing

# a sub-step moves a section's gap by at most this share of the largest initial gap
# difference across the face (misalignment plus crowning)
SUBSTEP_GAP_SHARE = 0.005
# the load counts as evened once K_Hbeta - 1 falls below this share of its unworn value
EVENED_SHARE = 0.1


@dataclass(frozen=True)
class FaceRunIn:
    """Per update of the transverse life: its cycles, the face's K_Hbeta over the pass
    (at the update's start), the largest wear on the path by the mean load and over the
    face, and the flank mean of the mean load and of the most worn section."""

    cycles: np.ndarray
    face_load_factor: np.ndarray  # the largest over the pass
    face_load_factor_mean: np.ndarray  # its mean over the pass's positions
    max_wear_mean_load_mm: np.ndarray
    max_wear_face_mm: np.ndarray
    mean_wear_mean_load_mm: np.ndarray
    mean_wear_worst_section_mm: np.ndarray
    # (updates, positions, points): each section's load over the mean at the update's
    # start and its wear at the update's end (DIR/face_life/face_NNN.csv)
    load_maps: np.ndarray
    wear_maps_mm: np.ndarray

    @property
    def wear_map_end_mm(self) -> np.ndarray:
        """(positions, points): each section's wear at each position's contact at the
        end."""
        return self.wear_maps_mm[-1]

    def table(self) -> pd.DataFrame:
        return pd.DataFrame({k: getattr(self, k) for k in self.__dataclass_fields__
                             if k not in ("load_maps", "wear_maps_mm")})

    def update_table(self, k: int, g_mm: np.ndarray, z_mm: np.ndarray) -> pd.DataFrame:
        """face_NNN.csv of update k (0-based): per position and point across the face
        the load over the mean at the update's start and the wear at its end."""
        g, z = np.meshgrid(g_mm, z_mm, indexing="ij")
        return pd.DataFrame({"g_mm": g.ravel(), "z_mm": z.ravel(),
                             "load_over_mean": self.load_maps[k].ravel(),
                             "wear_mm": self.wear_maps_mm[k].ravel()})


def check_run_in(case: Case) -> None:
    """The run-in's gap correction is linear in the load: a constant k_w only; a helical
    pair's reads each point's wear at its own place on the flank: one tooth pair."""
    if case.pair.helix_angle_deg != 0.0 and not one_pair_model(case):
        raise InputError(f"{case.source or case.name}: a helical pair's run-in follows "
                         "each point of the flank, and a model with neighbouring teeth "
                         "shares a section's load between teeth; set [mesh] pinion_teeth "
                         "= gear_teeth = 1, or run `gearwear face` without --run-in")
    if case.wear.law.law != "constant":
        raise InputError(f"{case.source or case.name}: wear.law = \"{case.wear.law.law}\": "
                         "the face's run-in scales the mean load's wear by each section's "
                         "load, which holds for a constant k_w only; remove the law to run "
                         "--run-in")


def path_wear(life_dir: Path, g_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cycles per update, (updates, positions) wear at the contact of each g: the
    pinion's plus a wearing gear's) from a life folder's history and wear_NNN.csv."""
    history = pd.read_csv(life_dir / "history.csv")
    wear = []
    for cycle in history["cycle"].astype(int):
        table = pd.read_csv(life_dir / "cycles" / f"wear_{cycle:03d}.csv")
        total = np.zeros(len(g_mm))
        for _, rows in table.groupby("body"):
            rows = rows.sort_values("g_mm")
            total += np.interp(g_mm, rows["g_mm"], rows["wear_mm"])
        wear.append(total)
    return history["cycles_done"].to_numpy(dtype=float), np.asarray(wear)


def _loads(unworn: list[FacePosition], points: FacePoints, gap_mm: np.ndarray,
           base_radius_mm: float) -> np.ndarray:
    """(positions, points) load per unit length over each position's mean, with each
    section's gap at each position (positions, points)."""
    ratios = []
    for p, r in enumerate(unworn):
        section = replace(points, gap_mm=gap_mm[p])
        _, torque = face_torques(r.curve, section, r.torque_Nmm, base_radius_mm,
                                 r.coupling, f"run-in, g = {r.g_mm:.3f} mm")
        ratios.append(torque * points.weight_mm.sum() / r.torque_Nmm)
    return np.asarray(ratios)


def evening_rate(result: FacePosition, face_width_mm: float, base_radius_mm: float
                 ) -> float:
    """1/mm: how fast the mean wear evens a linear spring's uneven gap at this position,
    c / w_m (the mesh stiffness at the mean load per unit length over that load): the
    uneven part decays as exp(-c W / w_m) with the mean wear W."""
    curve = result.curve
    mean = result.torque_Nmm / face_width_mm
    angle = float(np.interp(mean, curve.torque_Nmm_per_mm, curve.angle_rad))
    h = 1e-3 * max(angle - float(curve.angle_rad[0]), 1e-12)
    ends = curve.torque_at(np.array([angle - h, angle + h]))
    return float(ends[1] - ends[0]) / (2.0 * h) / (base_radius_mm * mean)


def _evened_update(loads: Callable, wear_gap, step_mm, rates, substep_mm: float):
    """One update's wear step (g,) of the mean load spread over the sections in
    sub-steps, each integrated as a linear spring's exponential evening (exact for one);
    ``loads``: with a wear gap (g, points), each section's load over the mean at each g
    and the pass's K_Hbeta (its largest, its mean over the positions). Returns the new
    wear gaps (g, points), the K_Hbeta and the loads at the update's start."""
    ratio, factor = loads(wear_gap)
    start = ratio
    parts = max(1, int(np.ceil(float(np.max(np.abs(step_mm[:, None] * (ratio - 1.0))))
                               / substep_mm)))
    sub = step_mm / parts
    effective = np.where(rates * sub > 1e-12, -np.expm1(-rates * sub) / np.maximum(
        rates, 1e-300), sub)
    for k in range(parts):
        if k:
            ratio, _ = loads(wear_gap)
        wear_gap = wear_gap + (ratio - 1.0) * effective[:, None]
    return wear_gap, factor, start


def run_in_over(loads: Callable, g_mm: np.ndarray, points: int,
                rates: np.ndarray, substep_mm: float, life_dir: Path) -> FaceRunIn:
    """The sections' wear gaps over the transverse life in ``life_dir`` at the path's
    ``g_mm``, ``loads`` giving each section's load over the mean at each g."""
    cycles, wear = path_wear(life_dir, g_mm)
    wear_gap = np.zeros((len(g_mm), points))
    factors, face_max, face_mean, load_maps, wear_maps = [], [], [], [], []
    previous = np.zeros(len(g_mm))
    for row in wear:
        wear_gap, factor, start = _evened_update(loads, wear_gap, row - previous, rates,
                                                 substep_mm)
        load_maps.append(start)
        previous = row
        sections = row[:, None] + wear_gap
        wear_maps.append(sections)
        factors.append(factor)
        face_max.append(float(sections.max()))
        face_mean.append(float(sections.mean(axis=0).max()))
    factors = np.asarray(factors)
    return FaceRunIn(cycles, factors[:, 0], factors[:, 1], wear.max(axis=1),
                     np.asarray(face_max), wear.mean(axis=1), np.asarray(face_mean),
                     np.asarray(load_maps), np.asarray(wear_maps))


def face_run_in(unworn: list[FacePosition], points: FacePoints, life_dir: Path,
                base_radius_mm: float) -> FaceRunIn:
    """A spur pair's sections' wear over the transverse life in ``life_dir``: sub-steps
    of SUBSTEP_GAP_SHARE of the initial gap's range across the face."""
    g = np.array([r.g_mm for r in unworn])
    gap0 = np.broadcast_to(points.gap_mm, (len(g), len(points.z_mm)))
    span = max(float(np.ptp(points.gap_mm)), 1e-6)
    width = float(points.weight_mm.sum())
    rates = np.array([evening_rate(r, width, base_radius_mm) for r in unworn])
    def loads(gap: np.ndarray):
        ratio = _loads(unworn, points, gap0 + gap, base_radius_mm)
        return ratio, (float(ratio.max()), float(ratio.max(axis=1).mean()))

    return run_in_over(loads, g, len(points.z_mm), rates, SUBSTEP_GAP_SHARE * span,
                       life_dir)


def run_in_summary(run_in: FaceRunIn, limit_mm: float) -> dict:
    """face.json's run_in block: the lives by the largest wear (mean load against the
    face's most worn section) and by the mean along the path, the most worn section's
    wear over the mean load's at the end, and when the load evened (the pass's mean
    K_Hbeta within a tenth of its unworn excess over 1: a position whose flank point does
    not wear, the pitch point or a tip, keeps its unworn K_Hbeta)."""
    mean = run_in.face_load_factor_mean
    evened = np.nonzero(mean - 1.0 <= EVENED_SHARE * (float(mean[0]) - 1.0))[0]
    return {
        "wear_limit_mm": limit_mm,
        "face_load_factor_first": float(run_in.face_load_factor[0]),
        "face_load_factor_last": float(run_in.face_load_factor[-1]),
        "face_load_factor_mean_first": float(mean[0]),
        "face_load_factor_mean_last": float(mean[-1]),
        "wear_ratio_max_end": float(run_in.max_wear_face_mm[-1]
                                    / run_in.max_wear_mean_load_mm[-1]),
        "wear_ratio_mean_end": float(run_in.mean_wear_worst_section_mm[-1]
                                     / run_in.mean_wear_mean_load_mm[-1]),
        "evened_at_cycles": (None if evened.size == 0 else 0.0 if evened[0] == 0
                             else float(run_in.cycles[evened[0] - 1])),
        "life_cycles_max_mean_load": first_crossing(run_in.cycles,
                                                     run_in.max_wear_mean_load_mm, limit_mm),
        "life_cycles_max_face": first_crossing(run_in.cycles, run_in.max_wear_face_mm,
                                                limit_mm),
        "life_cycles_mean_mean_load": first_crossing(
            run_in.cycles, run_in.mean_wear_mean_load_mm, limit_mm),
        "life_cycles_mean_worst_section": first_crossing(
            run_in.cycles, run_in.mean_wear_worst_section_mm, limit_mm),
    }


__all__ = ["EVENED_SHARE", "FaceRunIn", "SUBSTEP_GAP_SHARE", "check_run_in", "face_run_in",
           "path_wear", "run_in_summary"]
