"""The 3D check of the face's sections: one position of the pair solved by ccx as a 3D
body across the face width, against the sections of engines/face.py and helical.py.

The case's own plane mesh is stacked across the face (ccx/face_deck.py); node plane k
at z_k is placed as the section at z_k is in the section model: turned by the helix
(both gears by the section's roll offset z tan(beta) / r, so the section meets its mate
at g0 + z tan(beta_b)) and the gear turned on by the section's gap (misalignment,
crowning: gap / r_b1 of pinion roll). What the 3D body adds is what the sections leave
out: the tooth's shear across the face and the free face ends. The load per unit length
at a plane is, as a section's, its torque per mm over r_b1: the moment about the
pinion's centre of the rigid gear's reactions on that plane over the plane's width
(half a layer at the ends); the planes' moments sum to the torque.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..ccx.face_deck import FaceDeck, Stack, render_face_deck, stack_for
from ..ccx.results import read_dat_nodes
from ..ccx.solver import CcxInfo, run_ccx
from ..common.errors import InputError
from ..model.positions import Position
from ..wear.scene import ContactModel, Scene, rotate_about
from .face import face_gap_mm


@dataclass(frozen=True)
class Face3dResult:
    """One position solved in 3D: per node plane its z and load per unit length (N/mm,
    its torque per mm over r_b1), the pinion's rotation, the contact forces' moment
    about its centre (all planes), the size."""

    g_mm: float
    z_mm: np.ndarray
    load_N_per_mm: np.ndarray
    angle_rad: float
    moment_Nmm: float
    torque_Nmm: float
    nodes: int
    elements: int
    ccx_wall_s: float


def _section_turn(scene: Scene, z_mm: np.ndarray) -> np.ndarray:
    """The pinion roll (rad) that places each section: the helix's offset."""
    geo = scene.geo
    return z_mm * math.tan(geo.helix_angle_rad) / geo.pinion.reference_radius_mm


def _planes(scene: Scene, model: ContactModel, pos: Position, stack: Stack
            ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each plane's placed pinion and gear coordinates."""
    geo = scene.geo
    ratio = geo.pinion.teeth / geo.gear.teeth
    roll = pos.roll_rad + _section_turn(scene, stack.z_mm)
    gap_roll = face_gap_mm(scene.case, stack.z_mm) / geo.pinion.base_radius_mm
    pinion = [rotate_about(model.pinion.coordinates, r, model.pinion.center) for r in roll]
    gear = [rotate_about(model.gear.coordinates, -(r + d) * ratio, model.gear.center)
            for r, d in zip(roll, gap_roll, strict=True)]
    return pinion, gear


def _driven(model: ContactModel, pinion_planes: list[np.ndarray], stack: Stack
            ) -> list[tuple[int, float, float]]:
    mesh = model.pinion
    plane_ids = np.unique(np.concatenate([mesh.node_sets["RIM"], mesh.node_sets["SIDES"]]))
    rows = np.searchsorted(mesh.node_ids, plane_ids)
    out = []
    for k, xy in enumerate(pinion_planes):
        d = xy[rows] - np.asarray(mesh.center)
        out += [(int(n) + k * stack.node_offset, float(x), float(y))
                for n, (x, y) in zip(plane_ids, d, strict=True)]
    return out


def _check_model(scene: Scene, model: ContactModel) -> None:
    if not scene.rigid_master:
        raise InputError(f"{scene.case.source or scene.case.name}: the 3D check holds a "
                         "rigid gear (its reactions are the contact forces); the gear here "
                         "is elastic; use a steel gear or [wear] rigid_master = \"yes\"")


def _plane_moments(dat: Path, model: ContactModel, gear_planes: list[np.ndarray],
                   stack: Stack, pinion_center: tuple[float, float]) -> np.ndarray:
    """Per plane the moment about the pinion centre (N mm) of the contact forces on the
    pinion there: the rigid gear's reactions at its contact nodes (the .dat)."""
    block = read_dat_nodes(dat, "GEAR_CONTACT")[-1]
    plane = block.node_ids // stack.node_offset
    plane_id = block.node_ids - plane * stack.node_offset
    rows = np.searchsorted(model.gear.node_ids, plane_id)
    xy = np.array([gear_planes[k][r] for k, r in zip(plane, rows, strict=True)])
    f = block.values[:, :2]
    rel = xy - np.asarray(pinion_center)
    moments = np.zeros(len(stack.z_mm))
    np.add.at(moments, plane, rel[:, 0] * f[:, 1] - rel[:, 1] * f[:, 0])
    return -moments  # the reactions turn against the torque


def solve_3d_position(scene: Scene, model: ContactModel, pos: Position, layers: int,
                      start_angle_rad: float, work: Path, ccx: CcxInfo, threads: int = 1,
                      timeout_s: float | None = None, hold_z: bool = False
                      ) -> Face3dResult:
    """Solve the pair in 3D at ``pos`` (``layers`` across the face), started from the
    prescribed rotation ``start_angle_rad`` (the sections' solved one is a good start);
    ``hold_z``: every node's z held (plane strain on every plane, the check of the deck
    against the sections themselves)."""
    _check_model(scene, model)
    case = scene.case
    stack = stack_for([model.pinion, model.gear], case.face_width_mm, layers)
    pinion_planes, gear_planes = _planes(scene, model, pos, stack)
    spec = FaceDeck(
        case_name=case.name, label=f"position g = {pos.g_mm:.4f} mm (roll "
        f"{pos.roll_rad:.6f} rad)", rotation_node=model.rotation_node,
        pinion_center=model.pinion.center,
        driven_nodes=_driven(model, pinion_planes, stack),
        pinion_material=case.pinion_material, gear_material=case.gear_material,
        torque_Nmm=case.torque_Nmm, initial_angle_rad=start_angle_rad,
        contact_stiffness_N_per_mm3=case.wear.contact_stiffness_N_per_mm3,
        contact_change_fraction=case.wear.contact_change_fraction, hold_z=hold_z)
    work.mkdir(parents=True, exist_ok=True)
    deck = work / "face3d.inp"
    deck.write_text(render_face_deck(spec, model.pinion, pinion_planes, model.gear,
                                     gear_planes, stack))
    t0 = time.perf_counter()
    run_ccx(ccx, deck, threads=threads, step_name=f"3D check at g = {pos.g_mm:.3f} mm",
            timeout_s=timeout_s)
    wall = time.perf_counter() - t0
    dat = deck.with_suffix(".dat")
    angle = float(read_dat_nodes(dat, "PINION_ROTATION")[-1].values[0, 0])
    moments = _plane_moments(dat, model, gear_planes, stack, model.pinion.center)
    width = np.full(len(stack.z_mm), stack.z_mm[1] - stack.z_mm[0])
    width[[0, -1]] *= 0.5
    counts = (model.pinion.n_nodes + model.gear.n_nodes) * (layers + 1)
    elements = (model.pinion.n_elements + model.gear.n_elements) * layers
    load = moments / width / scene.geo.pinion.base_radius_mm
    return Face3dResult(pos.g_mm, stack.z_mm, load, angle, float(moments.sum()),
                        case.torque_Nmm, counts, elements, wall)


__all__ = ["Face3dResult", "solve_3d_position"]
