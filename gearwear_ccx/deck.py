"""CalculiX input decks rendered from the Jinja templates in ``templates/``.

The templates hold the deck's text; this module only prepares plain values for them
(rows of numbers, set names, step data), so a deck can be read and checked as CalculiX
input without reading Python.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2
import numpy as np

from . import __version__
from .case import Material
from .mesh import GearMesh, PairMesh

# Plane-strain CalculiX element for each mesh element type (quadratic quads with
# reduced integration, as usual for contact with quadratic elements in CalculiX).
PLANE_STRAIN_TYPES = {"tri3": "CPE3", "tri6": "CPE6", "quad4": "CPE4", "quad8": "CPE8R"}


def template_folder() -> Path:
    """The deck templates: installed as gearwear_ccx.templates (wheel or editable), or
    the checkout's templates/ when the package runs from a source tree uninstalled."""
    try:
        return Path(str(resources.files("gearwear_ccx.templates")))
    except ModuleNotFoundError:
        folder = Path(__file__).resolve().parent.parent / "templates"
        if not (folder / "mesh.inp.j2").is_file():
            raise FileNotFoundError(
                "the CalculiX deck templates are missing: reinstall gearwear-ccx "
                "(pip install .) or run from a complete checkout") from None
        return folder


def template_environment() -> jinja2.Environment:
    """Jinja environment over the deck templates."""
    folder = template_folder()
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(folder)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )


def _id_lines(ids: Iterable[int], per_line: int = 16) -> list[str]:
    """Comma-separated id lines without a trailing comma (ccx misreads one)."""
    arr = [str(int(i)) for i in ids]
    return [", ".join(arr[i:i + per_line]) for i in range(0, len(arr), per_line)]


def _gear_context(gm: GearMesh, element_types: dict[str, str]) -> dict:
    nodes = [(int(n), float(x), float(y))
             for n, (x, y) in zip(gm.node_ids, gm.coordinates, strict=True)]
    blocks = []
    for tname in sorted(gm.elements):
        conn = gm.elements[tname]
        ids = gm.element_ids[tname]
        rows = [[int(e), *map(int, row)] for e, row in zip(ids, conn, strict=True)]
        blocks.append({"ccx_type": element_types[tname], "rows": rows})
    node_sets = [(gm.set_name(k), _id_lines(v)) for k, v in sorted(gm.node_sets.items())
                 if k != "ALL"]
    surfaces = [(gm.set_name(k) + "_S", [(int(e), int(f)) for e, f in v])
                for k, v in sorted(gm.surfaces.items())]
    if not np.array_equal(gm.node_ids, np.arange(gm.node_ids[0], gm.node_ids[-1] + 1)):
        raise ValueError(f"{gm.name} node ids are not contiguous")
    return {"name": gm.name, "nodes": nodes, "blocks": blocks, "node_sets": node_sets,
            "surfaces": surfaces, "first_node": int(gm.node_ids[0]),
            "last_node": int(gm.node_ids[-1])}


def render_gear_meshes(gears: Sequence[GearMesh], case_name: str, roll_rad: float = 0.0,
                       element_types: dict[str, str] | None = None) -> str:
    """Mesh part of a deck for the given gears: nodes, elements, sets and surfaces."""
    types = element_types or PLANE_STRAIN_TYPES
    env = template_environment()
    counts = {"nodes": sum(gm.n_nodes for gm in gears),
              "elements": sum(gm.n_elements for gm in gears)}
    return env.get_template("mesh.inp.j2").render(
        version=__version__, case_name=case_name, counts=counts, roll_rad=roll_rad,
        gears=[_gear_context(gm, types) for gm in gears],
    )


def render_mesh(pair_mesh: PairMesh, case_name: str,
                element_types: dict[str, str] | None = None) -> str:
    """The mesh part of a deck: nodes, elements, sets and surfaces of both gears."""
    return render_gear_meshes(pair_mesh.gears, case_name, pair_mesh.pinion_roll_rad,
                              element_types)


def write_mesh_inp(pair_mesh: PairMesh, case_name: str, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(render_mesh(pair_mesh, case_name))
    return path


__all__ = ["PLANE_STRAIN_TYPES", "PositionDeck", "render_gear_meshes", "render_mesh",
           "render_position_deck", "template_environment", "write_mesh_inp"]



@dataclass(frozen=True)
class PositionDeck:
    """What one contact-position deck needs besides the mesh (see contact_position.inp.j2)."""

    case_name: str
    position: int
    roll_rad: float
    g_mm: float
    mesh_file: str
    rotation_node: int
    pinion_center: tuple[float, float]
    driven_nodes: list[tuple[int, float, float]]  # node, x - x_c, y - y_c
    pinion_material: Material
    gear_material: Material
    rigid_master: bool
    torque_Nmm_per_mm: float
    initial_angle_rad: float
    contact_stiffness_N_per_mm3: float
    increment: float = 1.0
    max_increments: int = 100


def render_position_deck(spec: PositionDeck) -> str:
    """Deck of one mesh position: contact initialisation by a prescribed pinion angle, then
    the torque with the angle released. The gear is held: all its nodes when rigid, its
    rim and sector sides when elastic."""
    mats = {m.name: m for m in (spec.pinion_material, spec.gear_material)}
    held = ["GEAR_NODES"] if spec.rigid_master else ["GEAR_RIM", "GEAR_SIDES"]
    output = "PINION_CONTACT" if spec.rigid_master else "CONTACT_NODES"
    return template_environment().get_template("contact_position.inp.j2").render(
        version=__version__, case_name=spec.case_name, position=spec.position,
        roll_rad=spec.roll_rad, g_mm=spec.g_mm, mesh_file=spec.mesh_file,
        rotation_node=spec.rotation_node, pinion_center=spec.pinion_center,
        materials=[{"name": _material_name(m), "youngs_modulus_MPa": m.youngs_modulus_MPa,
                    "poisson_ratio": m.poisson_ratio} for m in mats.values()],
        pinion_material=_material_name(spec.pinion_material),
        gear_material=_material_name(spec.gear_material),
        driven_nodes=spec.driven_nodes, held_sets=held, output_nodes=output,
        rigid_master=spec.rigid_master, torque_Nmm_per_mm=spec.torque_Nmm_per_mm,
        initial_angle_rad=spec.initial_angle_rad,
        contact_stiffness_N_per_mm3=spec.contact_stiffness_N_per_mm3,
        increment=spec.increment, max_increments=spec.max_increments,
    )


def _material_name(m: Material) -> str:
    """CalculiX material names: letters, digits, underscores (upper-cased by ccx)."""
    return "MAT_" + "".join(c if c.isalnum() else "_" for c in m.name).upper()
