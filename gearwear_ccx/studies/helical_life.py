"""The run-in across the face of a helical pair: its wear over the flank, point by point
of the profile and the face, and what the contact lines' uneven load costs in life
(`gearwear face --run-in` of a helical case).

The reference is the transverse section's own life (`gearwear life` of the spur pair
that is the helical pair's transverse section, gear/geometry.transverse_section, at the
same torque and face): update by update it gives the wear the transverse model's load
makes at each g of the path. A helical pair's flank point at (g, z) touches once per
engagement, when the face's middle is at g - z tan(beta_b) (one pair of the one-pair
model, engines/helical.py), and carries there its section's load w; under Archard's law
with a constant k_w the point wears the reference's wear at g times w over the
reference's load at g (the slip per unit of band travel is the transverse section's).
The difference from the reference opens the point's gap (engines/helical.FlankGap, read
by every tooth pair at its own g), and the sections' loads are found again with it, in
sub-steps small against the pair's elastic approach, as the spur run-in does
(studies/face_life.py). So the contact lines' uneven load, which an aligned helical pair
has too, wears into the flank and evens itself: the K_Hbeta followed is the largest load
per unit length along the contact lines over their mean (FacePosition.face_load_factor),
the pass's largest and its mean over the positions. The wear is the flank's own: with
the one-pair model's reference carrying the whole load on one pair, a helical pair
whose contact lines share it wears less than the transverse section.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..engines.condensed import CondensedBodies
from ..engines.face import FacePoints, FacePosition
from ..engines.face_coupling import FaceCoupling
from ..engines.helical import CurveGrid, FlankGap, face_on_grid
from ..gear.geometry import transverse_section
from ..inputs.case import Case, FaceSpec
from ..model.positions import Position, torque_per_width
from ..wear.scene import Scene
from .face_life import FaceRunIn, evening_rate, run_in_over

# a sub-step moves a point's gap by at most this share of the pair's elastic approach
# at the mean load (the load a point carries moves about as much)
SUBSTEP_APPROACH_SHARE = 0.05


def transverse_life_case(case: Case) -> Case:
    """The spur pair that is ``case``'s transverse section, its face even: the life the
    helical run-in spreads over the flank."""
    return replace(case, pair=transverse_section(case.pair), face=FaceSpec())


def reference_loads(scene: Scene, results: list[FacePosition]) -> np.ndarray:
    """The transverse section's load per unit length at every contact of ``results``
    (their order): what a contact's load is set against."""
    g = np.concatenate([r.contact_g() for r in results])
    return np.array([torque_per_width(scene.case, scene.geo, float(x)) for x in g]
                    ) / scene.geo.pinion.base_radius_mm


def load_ratios(results: list[FacePosition], points: FacePoints, reference: np.ndarray,
                g_mm: np.ndarray) -> np.ndarray:
    """(g, points): each point's load over the transverse section's (``reference``, per
    contact) at each g of the path, from every contact the pass's positions put at that
    point (interpolated in g between them; a point never reached takes the nearest)."""
    out = np.zeros((len(g_mm), len(points.z_mm)))
    rows = [(r.contact_points(points), r.contact_g(), r.load_N_per_mm) for r in results]
    point = np.concatenate([p for p, _, _ in rows])
    g = np.concatenate([c for _, c, _ in rows])
    ratio = np.concatenate([w for _, _, w in rows]) / reference
    for j in range(len(points.z_mm)):
        on = point == j
        order = np.argsort(g[on])
        out[:, j] = np.interp(g_mm, g[on][order], ratio[on][order])
    return out


def _elastic_angle(result: FacePosition, face_width_mm: float) -> float:
    """The transverse curve's elastic angle at the position's mean torque per mm."""
    curve = result.curve
    mean = result.torque_Nmm / face_width_mm
    return float(np.interp(mean, curve.torque_Nmm_per_mm, curve.angle_rad)
                 - curve.angle_rad[0])


def helical_run_in(scene: Scene, bodies: CondensedBodies, grid: CurveGrid,
                   positions: list[Position], unworn: list[FacePosition],
                   points: FacePoints, coupling: FaceCoupling | None, life_dir: Path
                   ) -> FaceRunIn:
    """The helical sections' wear over the transverse life in ``life_dir`` (module
    docstring), on the pass's curves (``grid``)."""
    g = np.array([p.g_mm for p in positions])
    rb = scene.geo.pinion.base_radius_mm
    width = float(points.weight_mm.sum())
    rates = np.array([evening_rate(r, width, rb) for r in unworn])
    approach_mm = rb * float(np.mean([_elastic_angle(r, width) for r in unworn]))
    reference = reference_loads(scene, unworn)  # the contacts stay where they are
    cache: dict = {}

    def loads(wear_gap: np.ndarray):
        worn = face_on_grid(scene, bodies, grid, positions, points, "run-in", coupling,
                            flank_gap=FlankGap(g, wear_gap), coupling_cache=cache)
        factors = np.array([r.face_load_factor(points) for r in worn])
        return (load_ratios(worn, points, reference, g),
                (float(factors.max()), float(factors.mean())))

    return run_in_over(loads, g, len(points.z_mm), rates,
                       SUBSTEP_APPROACH_SHARE * approach_mm, life_dir)


__all__ = ["SUBSTEP_APPROACH_SHARE", "helical_run_in", "load_ratios", "reference_loads",
           "transverse_life_case"]
