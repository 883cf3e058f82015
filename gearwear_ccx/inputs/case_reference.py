"""The case-file reference page (docs/case_reference.md), made from the schema the case
reader checks against: key, type, unit, default, allowed range, meaning. The page cannot
drift from the code: a test regenerates it and compares (tests/test_docs.py), and a key
without a meaning here fails it.

    python -m gearwear_ccx.inputs.case_reference > docs/case_reference.md
"""

from __future__ import annotations

from typing import Any

from .case import (
    BUILTIN_MATERIALS,
    DEFAULT_BAND_STEP,
    DEFAULT_BDM,
    DEFAULT_QUADRATURE,
    MESH_SIZES_PER_MODULE,
    REQUIRED,
    SCHEMA,
)

SECTIONS = (
    ("pair", "[pair]", "The pair's basic sizes."),
    ("pinion", "[pinion]", "The gear whose wear is computed (it always wears)."),
    ("gear", "[gear]", "The mating gear; it wears too when its material has a wear "
     "coefficient (or `wears = true`)."),
    ("load", "[load]", "The load on the pinion."),
    ("rack", "[rack]", "The basic rack profile the gears are cut with (optional)."),
    ("material", "[materials.NAME]", "A material (built in: "
     + ", ".join(f"`{m}`" for m in BUILTIN_MATERIALS) + "); a built-in one named here takes "
     "the keys given, a new one needs E and the Poisson ratio."),
    ("operation", "[operation]", "How the pair runs (optional): VDI 2736 Part 2's flank "
     "and root temperatures follow from it, and the materials' temperature tables are "
     "read at the flank temperature."),
    ("mesh", "[mesh]", "How the pair is meshed (optional)."),
    ("wear", "[wear]", "How the wear loop runs, and the wear law (optional)."),
)

# one line per key: what it means (why it is there when that is not obvious)
MEANINGS: dict[str, str] = {
    "pair.module_mm": "normal module m",
    "pair.pressure_angle_deg": "pressure angle of the basic rack",
    "pair.helix_angle_deg": "helix angle at the reference circle, > 0 a right-hand pinion "
                            "(`gearwear face`; the wear runs are spur only)",
    "pair.face_width_mm": "face width b (the plane-strain model is per mm of it)",
    "pair.center_distance_mm": "working centre distance",
    "pair.misalignment_um": "helix slope mismatch over the face width (ISO 6336-1's f_ma): "
                            "`gearwear face` gives the load across the face",
    "pinion.teeth": "number of teeth z",
    "pinion.profile_shift": "profile shift coefficient x",
    "pinion.tooth_thinning_mm": "circumferential thinning of the tooth (backlash)",
    "pinion.tip_edge_radius_mm": "radius rounding the tip corners (0: sharp)",
    "pinion.tip_relief_um": "tip relief C_a: material off the flank at the tip, normal to "
                            "it (0: none)",
    "pinion.tip_relief_start_diameter_mm": "diameter where the tip relief starts",
    "pinion.tip_relief_start_roll_mm": "the relief's start as a roll length from the base "
                                       "circle's tangent point (instead of the diameter)",
    "pinion.tip_relief_shape": "how the relief grows over the roll length to the tip",
    "pinion.lead_crowning_um": "lead crowning C_beta: the flank at the face ends below its "
                               "middle, a parabola (`gearwear face`)",
    "pinion.material": "material name: built in, or a [materials.NAME] of the case",
    "gear.wears": "whether the gear wears too",
    "load.torque_Nm": "torque on the pinion",
    "load.cycles": "load cycles of the pinion (run, vdi and fit need them; life finds them)",
    "rack.addendum_coefficient": "addendum over the module",
    "rack.dedendum_coefficient": "dedendum over the module",
    "rack.root_radius_coefficient": "rack tip radius over the module (the root fillet)",
    "material.youngs_modulus_MPa": "Young's modulus E",
    "material.poisson_ratio": "Poisson ratio",
    "material.wear_coefficient_mm3_per_Nm": "Archard/VDI 2736 wear coefficient k_w; none: "
    "the material does not wear",
    "material.wear_coefficient_table": "k_w against temperature, read at the gear's VDI "
    "2736 flank temperature (needs [operation]); replaces the constant",
    "material.youngs_modulus_table": "E against temperature, read at the flank "
    "temperature (needs [operation])",
    "material.root_strength_table": "root fatigue curve sigma_FN against load cycles "
    "(log-log; plastics only; POM and PA66 have a built-in fit)",
    "material.root_strength_by_temperature": "root fatigue curves by temperature, "
    "[[temperature_C, [[cycles, MPa], ...]], ...], read at the root temperature "
    "(needs [operation])",
    "material.max_flank_temperature_C": "highest flank temperature allowed in service, "
    "against VDI 2736-2's under [operation] (a life criterion)",
    "operation.speed_rpm": "pinion speed",
    "operation.ambient_C": "ambient temperature theta_0",
    "operation.duty_cycle": "relative duty cycle ED (1: continuous)",
    "operation.housing": "housing class: R_G 0, 0.03, 0.06 K m^2/W",
    "operation.housing_area_m2": "the housing's heat-transfer area A_G (needed when R_G > 0)",
    "operation.housing_resistance_K_m2_per_W": "R_G, overriding the housing class's",
    "operation.friction_coefficient": "flank friction coefficient in the power loss",
    "mesh.contact_size_mm": "element size on the active flanks",
    "mesh.global_size_mm": "element size away from them",
    "mesh.order": "element order: 1 linear, 2 quadratic",
    "mesh.element": "element shape",
    "mesh.pinion_teeth": "pinion teeth in the sector (3 or more: pairs share the load)",
    "mesh.gear_teeth": "gear teeth in the sector",
    "mesh.rim_depth_modules": "rim below the root, in modules, held at its bore",
    "mesh.active_margin_mm": "the fine band's reach past the path of contact",
    "mesh.fine_depth_mm": "depth below the flank kept at the contact size",
    "mesh.grading": "size growth per unit distance past the fine depth",
    "mesh.fillet_size_mm": "element size on the root fillets (0: as the field gives)",
    "mesh.slab_thickness_mm": "> 0: one layer of 3D elements (the seed's model), else 2D",
    "mesh.max_elements": "largest pair mesh run without --allow-large",
    "mesh.face_points": "points across the face width where misalignment or crowning make "
                         "the load uneven (trapezoidal rule; each point costs no solve)",
    "mesh.face_coupling": "3d: those sections coupled by the teeth's 3D stiffness (a ccx "
                          "export, docs/face.md); none: coupled only by the rotation, as "
                          "ISO 6336-1's face load factor",
    "wear.cycle_increments": "dN of each model to run (each must divide the cycles)",
    "wear.smoothing_passes": "smoothing passes over the wear field per update",
    "wear.smoothing_length_mm": "the node spacing smoothing_passes are meant at: a finer or "
                                "coarser mesh takes the binomial passes of the same reach "
                                "(the same wavelength filtered on every mesh)",
    "wear.smoothing": "smoothing rule: binomial, or the seed's neighbour average (eq. 6)",
    "wear.band_step_fraction": "spacing of the mesh positions, in Hertz half-widths",
    "wear.stagger_positions": "shift the position grid from cycle to cycle",
    "wear.quadrature": "how p ds is integrated between positions",
    "wear.rigid_master": "model the gear as rigid",
    "wear.contact_stiffness_N_per_mm3": "penalty slope of the contact (pressure per "
    "overclosure)",
    "wear.contact_change_fraction": "ccx contact convergence: share of contact elements "
    "that may still change",
    "wear.rigid_modulus_ratio": "rigid_master auto: rigid when E_gear / E_pinion is at "
    "least this",
    "wear.friction_coefficient": "Coulomb mu in the normal load (the rotating engine: in "
    "the contact)",
    "wear.min_element_quality": "stop when the worn mesh's scaled Jacobian drops below this",
    "wear.max_roughness": "stop when the wear's roughness rises past this",
    "wear.bdm_solver": "where the mesh-moving (BDM) step is solved",
    "wear.remesh_wear_elements": "re-mesh when the wear since the last mesh passes this "
    "many contact sizes",
    "wear.remesh_quality": "re-mesh when the moved mesh's quality falls below this share "
    "of the fresh mesh's",
    "wear.max_update_wear_elements": "--dN auto: no update wears deeper than this many "
    "contact sizes",
    "wear.engine": "how a pass is solved (docs/method.md)",
    "wear.rotating_increments": "increments of the rotating engine's pass",
    "wear.law": "the wear law: constant k_w, or k_w (p / p_ref)^n, or k_w by a pressure "
    "table",
    "wear.reference_pressure_MPa": "p_ref of the pressure power law",
    "wear.pressure_exponent": "n of the pressure power law",
    "wear.pressure_table": "factor on k_w against contact pressure (MPa)",
    "wear.depth_table": "factor on k_w against depth below the original flank (mm), from 0",
}

# defaults that are not one value: said in words
DEFAULT_TEXT: dict[str, str] = {
    "pair.center_distance_mm": "from the profile shifts",
    "load.cycles": "none",
    "gear.wears": "when its material has k_w",
    "pinion.tip_relief_start_diameter_mm": "the outer point of single contact",
    "gear.tip_relief_start_diameter_mm": "the outer point of single contact",
    "pinion.tip_relief_start_roll_mm": "none",
    "gear.tip_relief_start_roll_mm": "none",
    "mesh.contact_size_mm": f"{dict(MESH_SIZES_PER_MODULE)['contact_size_mm']:g} x module",
    "mesh.global_size_mm": f"{dict(MESH_SIZES_PER_MODULE)['global_size_mm']:g} x module",
    "wear.cycle_increments": "N and N/10 (Models 1 and 2)",
    "wear.band_step_fraction": "by engine: " + ", ".join(
        f"{e} {v:g}" for e, v in DEFAULT_BAND_STEP.items()),
    "wear.quadrature": "by engine: " + ", ".join(
        f"{e} {v}" for e, v in DEFAULT_QUADRATURE.items()),
    "wear.bdm_solver": "by engine: " + ", ".join(f"{e} {v}" for e, v in DEFAULT_BDM.items()),
    "wear.smoothing_length_mm": "none (smoothing_passes on any mesh)",
    "wear.reference_pressure_MPa": "none (needed by pressure_power)",
    "wear.pressure_exponent": "none (needed by pressure_power)",
    "material.wear_coefficient_mm3_per_Nm": "none",
    "operation.housing_area_m2": "none",
    "operation.housing_resistance_K_m2_per_W": "the housing class's",
    "operation.friction_coefficient": "[wear] friction_coefficient",
}


def _meaning(section: str, key: str) -> str:
    name = f"{section}.{key}"
    if name in MEANINGS:
        return MEANINGS[name]
    if section == "gear" and f"pinion.{key}" in MEANINGS:
        return MEANINGS[f"pinion.{key}"]
    raise KeyError(f"{name} has no meaning in case_reference.MEANINGS: add one line")


def _default(section: str, key: str, default: Any) -> str:
    name = f"{section}.{key}"
    if default is REQUIRED:
        return "**required**"
    if name in DEFAULT_TEXT:
        return DEFAULT_TEXT[name]
    if default == ():
        return "none"
    if isinstance(default, bool):
        return "true" if default else "false"
    if isinstance(default, str):
        return f'"{default}"'
    return f"{default:g}" if isinstance(default, float) else str(default)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def reference_markdown() -> str:
    """The whole page."""
    lines = ["# Case file reference", "",
             "Every key a case file (TOML) may hold, as `gearwear_ccx/inputs/case.py` checks it: "
             "a value outside its range, a key not listed or a table that does not "
             "increase is refused with exit code 2, naming the key. Units are in the key "
             "names (mm, N, MPa, s; `_deg`, `_C`, `_rpm`). Made by "
             "`python -m gearwear_ccx.inputs.case_reference > docs/case_reference.md`; "
             "`tests/test_docs.py` fails when this page is stale.", ""]
    for section, title, about in SECTIONS:
        lines += [f"## {title}", "", about, "",
                  "| key | type | unit | default | allowed | meaning |",
                  "|---|---|---|---|---|---|"]
        for key, (check, default) in SCHEMA[section].items():
            lines.append("| " + " | ".join(_cell(c) for c in (
                f"`{key}`", check.kind, check.unit or "-", _default(section, key, default),
                check.allowed, _meaning(section, key))) + " |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(reference_markdown(), end="")
