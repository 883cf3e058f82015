"""The 3D check's CalculiX deck: the transverse pair mesh stacked across the face width.

Each gear's plane mesh is copied onto node planes z_0 < ... < z_n across the face and
joined into hexahedra (quad4 -> C3D8, tri3 -> C3D6: the 3D counterparts of the plane
model's CPE4 / CPE3, so the two differ only by the third dimension). Every plane has its
own placement (the caller turns each plane's nodes: a helix turns the sections, a
misalignment turns the gear's), so the elements between planes are the twisted or
sheared hexahedra of the real flank. The pinion's rim and sector sides turn rigidly with
its one rotation unknown on every plane, their z held (the shaft); a rigid gear is held
at every node, and the reaction forces at its contact nodes are the contact forces, per
plane. Linear elements only (the default mesh order); ids: plane k of node n is
n + k * node_offset, layer k of element e is e + k * element_offset.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..common.version import __version__
from ..inputs.case import Material
from ..model.mesh import GearMesh
from .deck import _element_line, _id_lines, _material_name, template_environment

SOLID_TYPES = {"quad4": "C3D8", "tri3": "C3D6"}
_PLANE_TO_SOLID_FACE = 2  # a plane edge face Sk is the solid's side face S(k + 2)


@dataclass(frozen=True)
class Stack:
    """The node planes across the face and the id offsets that number them."""

    z_mm: np.ndarray  # (n + 1,) node planes
    node_offset: int
    element_offset: int

    @property
    def layers(self) -> int:
        return len(self.z_mm) - 1

    def node_ids(self, ids: np.ndarray) -> np.ndarray:
        """(planes, len(ids)) the 3D ids of plane nodes ``ids`` on every plane."""
        k = np.arange(len(self.z_mm))[:, None]
        return np.asarray(ids)[None, :] + k * self.node_offset


def stack_for(gears: Sequence[GearMesh], face_width_mm: float, layers: int) -> Stack:
    """Planes evenly across the face (z from its middle), offsets clearing every id."""
    top_node = max(int(gm.node_ids.max()) for gm in gears) + 2
    top_element = max(int(max(ids.max() for ids in gm.element_ids.values()))
                      for gm in gears) + 1
    return Stack(np.linspace(-0.5 * face_width_mm, 0.5 * face_width_mm, layers + 1),
                 10 ** len(str(top_node)), 10 ** len(str(top_element)))


def _check_linear(gm: GearMesh) -> None:
    other = set(gm.elements) - set(SOLID_TYPES)
    if other:
        raise ValueError(f"{gm.name}: the 3D check stacks linear elements only, not "
                         f"{sorted(other)}; mesh with [mesh] order = 1")


def _gear_block(gm: GearMesh, planes_xy: Sequence[np.ndarray], stack: Stack) -> dict:
    """Nodes, element rows, the contact surface and the node sets of one gear."""
    _check_linear(gm)
    nodes = []
    for k, (z, xy) in enumerate(zip(stack.z_mm, planes_xy, strict=True)):
        nodes += [(int(n) + k * stack.node_offset, float(x), float(y), float(z))
                  for n, (x, y) in zip(gm.node_ids, xy, strict=True)]
    blocks = []
    for tname in sorted(gm.elements):
        conn, ids = gm.elements[tname], gm.element_ids[tname]
        rows = []
        for layer in range(stack.layers):
            low, high = layer * stack.node_offset, (layer + 1) * stack.node_offset
            rows += [_element_line([int(e) + layer * stack.element_offset,
                                    *(int(n) + low for n in row),
                                    *(int(n) + high for n in row)])
                     for e, row in zip(ids, conn, strict=True)]
        blocks.append({"ccx_type": SOLID_TYPES[tname], "rows": rows})
    faces = [(int(e) + layer * stack.element_offset, int(f) + _PLANE_TO_SOLID_FACE)
             for layer in range(stack.layers) for e, f in gm.surfaces["CONTACT"]]
    contact_nodes = stack.node_ids(gm.node_sets["CONTACT"]).ravel()
    return {"name": gm.name, "nodes": nodes, "blocks": blocks, "surface": faces,
            "contact_nodes": _id_lines(contact_nodes),
            "all_nodes": _id_lines(stack.node_ids(gm.node_ids).ravel())}


@dataclass(frozen=True)
class FaceDeck:
    """What the 3D deck needs besides the meshes (face_3d.inp.j2)."""

    case_name: str
    label: str  # what is checked, for the deck's head
    rotation_node: int
    pinion_center: tuple[float, float]
    driven_nodes: list[tuple[int, float, float]]  # node, x - x_c, y - y_c (its plane)
    pinion_material: Material
    gear_material: Material
    torque_Nmm: float  # on the whole face
    initial_angle_rad: float
    contact_stiffness_N_per_mm3: float
    contact_change_fraction: float | None = None
    max_increments: int = 100
    hold_z: bool = False  # every node's z held: plane strain on every plane


def render_face_deck(spec: FaceDeck, pinion: GearMesh, pinion_planes: Sequence[np.ndarray],
                     gear: GearMesh, gear_planes: Sequence[np.ndarray], stack: Stack) -> str:
    """The whole 3D deck: both gears stacked, the rigid gear held, the pinion turned into
    mesh by a prescribed angle, then the torque with the angle released."""
    mats = {m.name: m for m in (spec.pinion_material, spec.gear_material)}
    return template_environment().get_template("face_3d.inp.j2").render(
        version=__version__, case_name=spec.case_name, label=spec.label,
        gears=[_gear_block(pinion, pinion_planes, stack),
               _gear_block(gear, gear_planes, stack)],
        layers=stack.layers, face_width_mm=float(stack.z_mm[-1] - stack.z_mm[0]),
        rotation_node=spec.rotation_node, pinion_center=spec.pinion_center,
        driven_nodes=spec.driven_nodes,
        driven_ids=_id_lines([n for n, _, _ in spec.driven_nodes]),
        materials=[{"name": _material_name(m), "youngs_modulus_MPa": m.youngs_modulus_MPa,
                    "poisson_ratio": m.poisson_ratio} for m in mats.values()],
        pinion_material=_material_name(spec.pinion_material),
        gear_material=_material_name(spec.gear_material),
        torque_Nmm=spec.torque_Nmm, initial_angle_rad=spec.initial_angle_rad,
        contact_stiffness_N_per_mm3=spec.contact_stiffness_N_per_mm3,
        contact_change_fraction=spec.contact_change_fraction,
        max_increments=spec.max_increments, hold_z=spec.hold_z)


def render_face_stiffness_deck(case_name: str, body: GearMesh,
                               planes_xy: Sequence[np.ndarray], stack: Stack,
                               material: Material) -> str:
    """One body stacked across the face with its rim and sector sides held on every
    plane, as a matrix-storage deck (face_stiffness.inp.j2)."""
    held = np.unique(np.concatenate([body.node_sets["RIM"], body.node_sets["SIDES"]]))
    return template_environment().get_template("face_stiffness.inp.j2").render(
        version=__version__, case_name=case_name, body=_gear_block(body, planes_xy, stack),
        layers=stack.layers, face_width_mm=float(stack.z_mm[-1] - stack.z_mm[0]),
        held_ids=_id_lines(stack.node_ids(held).ravel()),
        material={"name": _material_name(material),
                  "youngs_modulus_MPa": material.youngs_modulus_MPa,
                  "poisson_ratio": material.poisson_ratio})


__all__ = ["FaceDeck", "SOLID_TYPES", "Stack", "render_face_deck",
           "render_face_stiffness_deck", "stack_for"]
