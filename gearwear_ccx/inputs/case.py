"""Case files: TOML read with tomllib, checked key by key, turned into typed objects.

A case names the pair, the two gears, the load and the materials; optional sections set
the basic rack and the mesh. Every problem is reported as an :class:`InputError` that
names the file, the key and what is allowed, so a user can fix it without reading code.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..common.errors import InputError
from ..gear.geometry import BasicRack, GearSpec, PairSpec, pair_geometry
from ..gear.relief import SHAPES as RELIEF_SHAPES
from .operation import (
    HOUSINGS,
    OperatingConditions,
    ToothTemperatures,
    at_temperature,
    is_plastic,
    pair_kind,
    tooth_temperatures,
)
from .wear_law import LAWS, WearLaw


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material with an optional Archard/VDI 2736 wear coefficient."""

    name: str
    youngs_modulus_MPa: float
    poisson_ratio: float
    wear_coefficient_mm3_per_Nm: float | None = None  # None: this material does not wear
    # (temperature C, value) rows, evaluated at the VDI 2736 flank temperature of the
    # case's [operation] (case._materials_at_operation); empty: the constant above
    wear_coefficient_table: tuple[tuple[float, float], ...] = ()
    youngs_modulus_table: tuple[tuple[float, float], ...] = ()
    # (load cycles, sigma_FN MPa) rows: the root fatigue curve, log-log interpolated
    # (standards/strength.py); empty: the built-in fit where there is one (POM, PA66)
    root_strength_table: tuple[tuple[float, float], ...] = ()
    # the highest flank temperature the material allows in service (C); None: not rated
    max_flank_temperature_C: float | None = None
    # (temperature C, root_strength_table) rows: the curve at VDI 2736-2's root
    # temperature is interpolated from them when the case is read (into the table above)
    root_strength_by_temperature: tuple = ()

    @property
    def wear_coefficient_mm3_per_Nmm(self) -> float:
        """k_w in mm^3/(N mm), the unit that multiplies N/mm * mm sliding."""
        if self.wear_coefficient_mm3_per_Nm is None:
            raise InputError(f"material {quoted(self.name)} has no "
                             "wear_coefficient_mm3_per_Nm; set it under "
                             f"[materials.{key_text(self.name)}]")
        return self.wear_coefficient_mm3_per_Nm / 1000.0


# Built-in library. Elastic constants are typical unfilled grades at room temperature
# (manufacturers' data sheets); POM's values and wear coefficient are those of the seed
# paper's Table 1 (VDI 2736 value for POM against steel). A wear coefficient is given
# only where a source states it: set it in the case for the others.
BUILTIN_MATERIALS: Mapping[str, Material] = {
    "POM": Material("POM", 2600.0, 0.386, 3.4e-6),
    "PA66": Material("PA66", 1800.0, 0.39, None),
    "PEEK": Material("PEEK", 3700.0, 0.40, None),
    "steel": Material("steel", 210000.0, 0.28, None),
}


# Mesh sizes of a case that does not give them, per mm of module. Contact 0.018: the
# coarsest measured within 2 % of the converged reference (benchmarks/RESULTS.md; at the
# seed's m = 2.5 mm that is 0.045 mm, 1.05 % off, where the seed's 0.05 mm is 2.2 % off).
MESH_SIZES_PER_MODULE = (("contact_size_mm", 0.018), ("global_size_mm", 0.4))

# Largest pair mesh (elements of both sectors) meshed and run without --allow-large: at
# it a position takes ccx about a CPU minute and 1 GB, a pass some 15 min on 2 cores
# (measured, benchmarks/size_estimate.md); the finest hard case is half of it.
DEFAULT_MAX_ELEMENTS = 50_000


@dataclass(frozen=True)
class MeshSettings:
    """How the pair is meshed: fine only on the active flanks, coarse elsewhere."""

    contact_size_mm: float = 0.045  # the seed's module times MESH_SIZES_PER_MODULE
    global_size_mm: float = 1.0
    order: int = 1  # 1: linear (fastest at equal error, see benchmarks), 2: quadratic
    element: str = "quad"  # "quad" (recombined, a few triangles remain) or "tri"
    pinion_teeth: int = 1  # one tooth pair carries the load (seed's Model 1 set-up)
    gear_teeth: int = 1
    rim_depth_modules: float = 3.0  # rim (shaft connection) this many modules below root
    active_margin_mm: float = 0.3  # fine band reaches this far beyond the path of contact
    fine_depth_mm: float = 0.3  # depth below the flank kept at the contact size
    grading: float = 0.3  # size growth per unit distance beyond the fine depth
    # > 0: the root fillets (both sides of every tooth, the root arc) at this size, for
    # the root stress; 0: they take the size the flanks' field gives them
    fillet_size_mm: float = 0.0
    slab_thickness_mm: float = 0.0  # > 0: one-layer 3D slab (the seed's model), else 2D
    max_elements: int = DEFAULT_MAX_ELEMENTS  # refuse larger pair meshes (sizing.py)
    face_points: int = 41  # points across the face width where the face is not even
    # "3d": the face's sections coupled by the teeth's 3D stiffness (engines/
    # face_coupling.py); "none": sections coupled only by the rotation (ISO 6336-1's model)
    face_coupling: str = "3d"


@dataclass(frozen=True)
class FaceSpec:
    """What makes the load uneven across the face width (mm): the helix slope mismatch
    over the face (ISO 6336-1's f_ma) and each gear's lead crowning (the flank at the
    face ends below its middle, a parabola)."""

    misalignment_mm: float = 0.0
    pinion_crowning_mm: float = 0.0
    gear_crowning_mm: float = 0.0

    @property
    def even(self) -> bool:
        """No misalignment, no crowning: every section of the face carries alike."""
        return (self.misalignment_mm == 0.0 and self.pinion_crowning_mm == 0.0
                and self.gear_crowning_mm == 0.0)


@dataclass(frozen=True)
class WearSettings:
    """How the wear loop runs (defaults: the seed's Model 1 and Model 2)."""

    cycle_increments: tuple[int, ...] = ()  # empty: (N, N/10) - Model 1 and Model 2
    smoothing_passes: int = 1
    # the node spacing smoothing_passes are meant at: each mesh then takes the passes that
    # keep their reach (wear/archard.reach_passes); None: smoothing_passes on any mesh
    smoothing_length_mm: float | None = None
    smoothing: str = "binomial"  # damps node-to-node waves; "neighbours": seed eq. 6
    band_step_fraction: float = 0.5  # positions: band moves this many half-widths
    #                                  (a case that does not set it: by engine)
    stagger_positions: bool = True  # shift the position grid from cycle to cycle
    quadrature: str = "transport"  # or "prepomax"
    rigid_master: str = "auto"  # "auto": rigid if E_gear >= 20 E_pinion; "yes" / "no"
    contact_stiffness_N_per_mm3: float = 1.0e5  # linear pressure-overclosure slope (seed)
    # a position's contact counts as converged once fewer than this share of its contact
    # elements change in a Newton iteration (ccx's delcon; ccx's own default is 0.001):
    # 0.02 takes 0.84 of ccx's Newton iterations at the same error (RESULTS.md, round 3)
    contact_change_fraction: float = 0.02
    rigid_modulus_ratio: float = 20.0
    friction_coefficient: float = 0.0  # Coulomb mu, in the normal load (see positions.py)
    min_element_quality: float = 0.05  # stop when the worn mesh's scaled Jacobian drops below
    max_roughness: float = 100.0  # stop when the applied wear's roughness rises past this
    bdm_solver: str = "scipy"  # "ccx": the BDM step as a CalculiX deck; "scipy": the same
    #                            solve (a case that does not set it: by engine, DEFAULT_BDM)
    # re-mesh the worn pair from its outline when the wear since the last mesh exceeds
    # this many contact element sizes, or the moved mesh's lowest scaled Jacobian falls
    # below remesh_quality times the fresh mesh's (see update.py)
    remesh_wear_elements: float = 3.0
    remesh_quality: float = 0.6
    # --dN auto: no update wears a node deeper than this many contact element sizes
    max_update_wear_elements: float = 0.5
    # how a pass is solved: "condensed" (ccx's stiffness once per mesh, the positions'
    # contact on the condensed flanks: docs/method.md), "positions" (ccx solves every
    # static mesh position: the reference; frictionless, friction in the normal load) or
    # "rotating" (the seed's model: one ccx run turning the pair through the mesh in
    # rotating_increments increments with Coulomb friction; 120 is 0.9-1.05 % in the band
    # from 240, 60 is 3.7 %)
    engine: str = "condensed"
    rotating_increments: int = 120
    law: WearLaw = WearLaw()  # k_w's dependence on pressure and depth (wear_law.py)


@dataclass(frozen=True)
class Case:
    """A complete, checked case.

    The pinion always wears. ``gear_wears``: the gear wears too when its material has a
    wear coefficient, or when the case says ``[gear] wears = true`` (refused without a
    coefficient); ``wears = false`` keeps it unworn even when its material has one.
    """

    name: str
    source: Path | None
    pair: PairSpec
    face_width_mm: float
    pinion_material: Material
    gear_material: Material
    torque_Nm: float
    cycles: int | None  # load cycles of the pinion; only `gearwear life` runs without
    mesh: MeshSettings
    wear: WearSettings = WearSettings()
    gear_wears: bool = False  # the pinion always wears; the gear as its case says
    operation: OperatingConditions | None = None  # [operation]; None: not given
    # VDI 2736 Part 2 temperatures of both gears under [operation] (empty without it);
    # the materials above are already taken at their gear's flank temperature
    temperatures: tuple[ToothTemperatures, ...] = ()
    face: FaceSpec = FaceSpec()  # misalignment and crowning (the face load, engines/face)

    @property
    def torque_Nmm(self) -> float:
        return self.torque_Nm * 1000.0

    def load_cycles(self, command: str) -> int:
        """[load] cycles, which every command but `gearwear life` needs."""
        if self.cycles is None:
            raise InputError(f"{self.source or self.name}: load.cycles is missing: "
                             f"`gearwear {command}` needs the load cycles to run (only "
                             "`gearwear life` finds them itself)")
        return self.cycles

    def even_face(self) -> None:
        """The wear run models one transverse section carrying the face's mean load: it
        refuses a helix, misalignment and crowning, which `gearwear face` takes."""
        if self.face.even and self.pair.helix_angle_deg == 0.0:
            return
        keys = ("pair.helix_angle_deg" if self.face.even else
                "pair.misalignment_um or a lead_crowning_um")
        raise InputError(
            f"{self.source or self.name}: {keys} is set, and the wear runs (gearwear "
            "run, life, sweep, fit) follow the wear of one transverse section under the "
            "face's mean load (the wear across the face is not modelled yet); `gearwear "
            "face` gives the unworn pair's load across the face; remove the keys to run "
            "the wear")

    def spur_only(self, command: str) -> None:
        """Refuse a helical pair where only the spur pair's formulas are built."""
        if self.pair.helix_angle_deg != 0.0:
            raise InputError(
                f"{self.source or self.name}: pair.helix_angle_deg = "
                f"{self.pair.helix_angle_deg:g}, and `gearwear {command}` has VDI 2736's "
                "spur formulas only (the helical ones are not built); `gearwear face` and "
                "`gearwear geometry` take the helix, or set helix_angle_deg = 0")

    def cycle_increments(self) -> tuple[int, ...]:
        """The dN of each model to run: as set, else the seed's Model 1 and Model 2."""
        self.load_cycles("run")
        if self.wear.cycle_increments:
            return self.wear.cycle_increments
        if self.cycles % 10 == 0 and self.cycles >= 10:
            return (self.cycles, self.cycles // 10)
        return (self.cycles,)

    def master_is_rigid(self) -> bool:
        """Whether the gear (master) is modelled as rigid (see WearSettings.rigid_master);
        a gear that wears is elastic (a rigid one has no mesh to move)."""
        if self.gear_wears:
            return False
        if self.wear.rigid_master == "auto":
            ratio = self.gear_material.youngs_modulus_MPa / self.pinion_material.youngs_modulus_MPa
            return ratio >= self.wear.rigid_modulus_ratio
        return self.wear.rigid_master == "yes"


# --------------------------------------------------------------------------------------
# Schema: per section, key -> (checker, required, default). Checkers return the value or
# raise ValueError with the allowed range.
# --------------------------------------------------------------------------------------

Checker = Callable[[Any], Any]
# TOML's integers are 64-bit (tomllib reads any length): beyond them a count is no count
TOML_INT_MIN, TOML_INT_MAX = -2**63, 2**63 - 1
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def quoted(text: str) -> str:
    """A string in double quotes with its unprintable characters escaped, so that a
    message that shows it stays on one line."""
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif c.isprintable():
            out.append(c)
        else:
            out.append(f"\\u{ord(c):04x}" if ord(c) <= 0xFFFF else f"\\U{ord(c):08x}")
    return '"' + "".join(out) + '"'


def key_text(key: str) -> str:
    """A key as TOML writes it: bare when it can be, else quoted."""
    return key if _BARE_KEY.fullmatch(key) else quoted(key)


def shown(value: Any, limit: int = 80) -> str:
    """A value in a message: its repr (one line), cut to ``limit`` characters (a list of
    100,000 numbers is not printed whole)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"an integer of {int(value.bit_length() * math.log10(2)) + 1} digits"
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
            unit: str = "", least: float | None = None) -> Checker:
    """A finite number in [lo, hi] ((lo, hi] with lo_open); ``least``: the smallest one
    above lo that means something (a torque of 1e-300 N m underflows the wear to 0)."""
    def check(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"must be a number{(' in ' + unit) if unit else ''}, "
                             f"got {type(v).__name__} {shown(v)}")
        if isinstance(v, int) and not TOML_INT_MIN <= v <= TOML_INT_MAX:
            raise ValueError(f"= {shown(v)} is past TOML's 64-bit integers")
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"must be finite, got {v}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise ValueError(f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            raise ValueError(f"must be <= {hi:g}{(' ' + unit) if unit else ''}, got {v:g}")
        if least is not None and v < least:
            raise ValueError(f"must be at least {least:g}{(' ' + unit) if unit else ''}, "
                             f"got {v:g}")
        return v
    return _described(check, "number", unit, _range_text(lo, hi, lo_open, least))


def _range_text(lo: float | None, hi: float | None, lo_open: bool = False,
                least: float | None = None) -> str:
    """The allowed range as the case reference (docs/case_reference.md) prints it."""
    low = f"{least:g}" if least is not None else (f"{lo:g}" if lo is not None else None)
    bracket = "(" if lo_open and least is None else "["
    if low is None and hi is None:
        return "any finite"
    if hi is None:
        return f"> {low}" if bracket == "(" else f">= {low}"
    if low is None:
        return f"<= {hi:g}"
    return f"{bracket}{low}, {hi:g}]"


def _described(check: Checker, kind: str, unit: str = "", allowed: str = "") -> Checker:
    """A checker that says what it takes (type, unit, range) for the case reference."""
    check.kind, check.unit, check.allowed = kind, unit, allowed  # type: ignore[attr-defined]
    return check


def _integer(lo: int, hi: int | None = None) -> Checker:
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"must be a whole number, got {type(v).__name__} {shown(v)}")
        if v < lo or (hi is not None and v > hi):
            raise ValueError(f"must be between {lo} and {hi}, got {shown(v)}"
                             if hi is not None else f"must be >= {lo}, got {shown(v)}")
        if v > TOML_INT_MAX:
            raise ValueError(f"= {shown(v)} is past TOML's 64-bit integers")
        return v
    return _described(check, "integer", "", f"[{lo}, {hi}]" if hi is not None else f">= {lo}")


def _string(choices: tuple[str, ...] | None = None) -> Checker:
    def check(v: Any) -> str:
        if not isinstance(v, str) or not v.strip():
            raise ValueError(f"must be a non-empty string, got {shown(v)}")
        if choices is not None and v not in choices:
            raise ValueError(f"must be one of {', '.join(choices)}; got {shown(v)}")
        return v
    return _described(check, "string", "", " | ".join(f'"{c}"' for c in choices)
                      if choices else "non-empty")


def _int_list(v: Any) -> tuple[int, ...]:
    if not isinstance(v, list) or not v:
        raise ValueError(f"must be a non-empty list of whole numbers, got {shown(v)}")
    out = []
    for item in v:
        if (isinstance(item, bool) or not isinstance(item, int) or item < 1
                or item > TOML_INT_MAX):
            raise ValueError(f"must hold whole numbers from 1 to 2^63 - 1, got {shown(item)}")
        out.append(item)
    return tuple(out)


def _boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"must be true or false, got {shown(v)}")
    return v


# helical pairs up to this helix angle (ISO 6336-1's mesh stiffness holds to 30 degrees)
MAX_HELIX_DEG = 30.0


def _rigid(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    return _string(("auto", "yes", "no"))(v)


def _helix(v: Any) -> float:
    v = _number(unit="degrees")(v)
    if abs(v) > MAX_HELIX_DEG:
        raise ValueError(f"allowed -{MAX_HELIX_DEG:g} to {MAX_HELIX_DEG:g} degrees (the "
                         f"pinion's hand: > 0 right, < 0 left), got {v:g}")
    return v


_described(_int_list, "list of integers", "", ">= 1 each")
_described(_boolean, "boolean", "", "true | false")
_described(_rigid, "string or boolean", "", '"auto" | "yes" | "no" (true | false)')
_described(_helix, "number", "degrees", f"-{MAX_HELIX_DEG:g} to {MAX_HELIX_DEG:g}")


def _table(x_name: str, x_unit: str, value: Checker, *, x_lo: float | None = None
           ) -> Checker:
    """A table of [x, value] rows, at least two, x strictly increasing (from ``x_lo``
    when given), each value checked by ``value``: what is interpolated between rows."""
    x_check = _number(x_lo, unit=x_unit)

    def check(v: Any) -> tuple[tuple[float, float], ...]:
        if not isinstance(v, list) or len(v) < 2:
            raise ValueError(f"must be a list of at least two [{x_name}, value] rows, got "
                             f"{shown(v)}")
        rows = []
        for i, row in enumerate(v):
            if not isinstance(row, list) or len(row) != 2:
                raise ValueError(f"row {i + 1} must be [{x_name}, value], got {shown(row)}")
            try:
                rows.append((x_check(row[0]), value(row[1])))
            except ValueError as err:
                raise ValueError(f"row {i + 1}: {err}") from None
        for i in range(1, len(rows)):
            if rows[i][0] <= rows[i - 1][0]:
                raise ValueError(f"must have {x_name} strictly increasing, but row {i + 1} "
                                 f"({rows[i][0]:g}) does not exceed row {i} "
                                 f"({rows[i - 1][0]:g})")
        return tuple(rows)
    return _described(check, "table", "", f"[[{x_name} ({x_unit}), value], ...] with "
                      f"{x_name} increasing{f' from {x_lo:g}' if x_lo is not None else ''}; "
                      f"values {getattr(value, 'allowed', '')} {getattr(value, 'unit', '')}"
                      .rstrip())


_FACTOR = _number(0.0, 1.0e6, lo_open=True)
_ROOT_STRESS = _number(0.0, 1.0e5, lo_open=True, unit="MPa", least=1.0e-3)


def _falling_table(x_name: str, x_unit: str, value: Checker, *, x_lo: float | None = None
                   ) -> Checker:
    """A :func:`_table` whose values never rise with x and fall somewhere: a fatigue
    curve (the stress a part carries falls with the cycles it must carry it for)."""
    rows_of = _table(x_name, x_unit, value, x_lo=x_lo)

    def check(v: Any) -> tuple[tuple[float, float], ...]:
        rows = rows_of(v)
        for i in range(1, len(rows)):
            if rows[i][1] > rows[i - 1][1]:
                raise ValueError(f"must not rise with {x_name}, but row {i + 1} "
                                 f"({rows[i][1]:g}) exceeds row {i} ({rows[i - 1][1]:g}): "
                                 "a fatigue curve falls as the cycles grow")
        if rows[-1][1] == rows[0][1]:
            raise ValueError("does not fall with the cycles: give at least two stresses")
        return rows
    return _described(check, "table", "", f"[[{x_name}, value], ...] with {x_name} "
                      f"increasing from {x_lo:g} and values falling; values "
                      f"{getattr(value, 'allowed', '')} {getattr(value, 'unit', '')}".rstrip())

_REQUIRED = object()
REQUIRED = _REQUIRED  # the default of a key a case must give (the case reference reads it)
ENGINES = ("positions", "rotating", "condensed")
# fewer increments than this put a band node's whole contact into one or two increments
# (10 gave a 24,000 MPa spike and 58 % off VDI 2736 on the seed case)
MIN_ROTATING_INCREMENTS = 10
# the quadrature of each engine when the case does not choose: the transport rule for
# positions a half-width apart, PrePoMax's (the seed's) for the rotating increments
DEFAULT_QUADRATURE = {"positions": "transport", "rotating": "prepomax",
                      "condensed": "transport"}
# the BDM of each engine when the case does not choose: the ccx engines run it as a
# CalculiX deck (PrePoMax's way); the condensed engine, whose update is otherwise
# milliseconds of contact, solves the same problem in scipy (0.06 s against ccx's 0.4 s
# on the seed mesh, the same displacements to the .frd's digits: tests/test_bdm.py)
DEFAULT_BDM = {"positions": "ccx", "rotating": "ccx", "condensed": "scipy"}
# the positions' spacing of each engine when the case does not choose, in Hertz
# half-widths: 0.75 for ccx's positions (benchmarks/RESULTS.md, round 2); closer for the
# condensed engine, whose positions cost milliseconds (benchmarks/condensed_defaults.md)
DEFAULT_BAND_STEP = {"positions": 0.75, "rotating": 0.75, "condensed": 0.5}

# Magnitudes past any gear (torques above 10^7 N m or below 1 uN m, modules below 0.01 mm,
# faces over 10 m, moduli outside 1 MPa - 10^7 MPa, wear coefficients outside 1e-12 - 1
# mm^3/(N m), mesh sizes below 0.1 um) are refused with their range, not carried on: the
# forces, wear and element counts derived from them leave the floats (inf, or a 0 that
# divides), as generated cases showed (tests/test_inputs_property.py).
SCHEMA: dict[str, dict[str, tuple[Checker, Any]]] = {
    "pair": {
        "module_mm": (_number(0.0, 100.0, lo_open=True, unit="mm", least=0.01), _REQUIRED),
        "pressure_angle_deg": (_number(10.0, 35.0, unit="degrees"), 20.0),
        "helix_angle_deg": (_helix, 0.0),
        "face_width_mm": (_number(0.0, 10_000.0, lo_open=True, unit="mm", least=0.01),
                          _REQUIRED),
        "center_distance_mm": (_number(0.0, lo_open=True, unit="mm"), None),
        "misalignment_um": (_number(0.0, 1.0e4, unit="um"), 0.0),
    },
    "pinion": {
        "teeth": (_integer(5, 1000), _REQUIRED),
        "profile_shift": (_number(-1.5, 1.5), 0.0),
        "tooth_thinning_mm": (_number(0.0, unit="mm"), 0.0),
        "tip_edge_radius_mm": (_number(0.0, unit="mm"), 0.0),
        "tip_relief_um": (_number(0.0, 1.0e6, unit="um"), 0.0),
        "tip_relief_start_diameter_mm": (_number(0.0, lo_open=True, unit="mm"), None),
        "tip_relief_start_roll_mm": (_number(0.0, unit="mm"), None),
        "tip_relief_shape": (_string(RELIEF_SHAPES), "linear"),
        "lead_crowning_um": (_number(0.0, 1.0e4, unit="um"), 0.0),
        "material": (_string(), _REQUIRED),
    },
    "load": {
        "torque_Nm": (_number(0.0, 1.0e7, lo_open=True, unit="N m", least=1.0e-6),
                      _REQUIRED),
        "cycles": (_integer(1), None),  # needed by run and vdi, not by life
    },
    "rack": {
        "addendum_coefficient": (_number(0.5, 1.5), 1.0),
        "dedendum_coefficient": (_number(0.6, 2.0), 1.25),
        "root_radius_coefficient": (_number(0.0, 0.6), 0.38),
    },
    "mesh": {
        "contact_size_mm": (_number(0.0, lo_open=True, unit="mm", least=1.0e-4), 0.045),
        "global_size_mm": (_number(0.0, lo_open=True, unit="mm", least=1.0e-4), 1.0),
        "order": (_integer(1, 2), 1),
        "element": (_string(("quad", "tri")), "quad"),
        "pinion_teeth": (_integer(1, 9), 1),
        "gear_teeth": (_integer(1, 9), 1),
        "rim_depth_modules": (_number(0.5, 50.0), 3.0),
        "active_margin_mm": (_number(0.0, unit="mm"), 0.3),
        "fine_depth_mm": (_number(0.0, unit="mm"), 0.3),
        "grading": (_number(0.05, 2.0), 0.3),
        "fillet_size_mm": (_number(0.0, unit="mm"), 0.0),
        "slab_thickness_mm": (_number(0.0, unit="mm"), 0.0),
        "max_elements": (_integer(1), DEFAULT_MAX_ELEMENTS),
        "face_points": (_integer(3, 1001), 41),
        "face_coupling": (_string(("3d", "none")), "3d"),
    },
    "wear": {
        "cycle_increments": (_int_list, ()),
        "smoothing_passes": (_integer(0, 1000), 1),
        "smoothing_length_mm": (_number(0.0, lo_open=True, unit="mm", least=1.0e-4), None),
        "smoothing": (_string(("neighbours", "binomial")), "binomial"),
        "band_step_fraction": (_number(0.05, 4.0), None),  # None: by engine
        "stagger_positions": (_boolean, True),
        "quadrature": (_string(("transport", "prepomax")), None),  # None: by engine
        "rigid_master": (_rigid, "auto"),
        "contact_stiffness_N_per_mm3": (_number(0.0, lo_open=True, unit="N/mm^3"), 1.0e5),
        "contact_change_fraction": (_number(0.0, 0.5, lo_open=True), 0.02),
        "rigid_modulus_ratio": (_number(1.0), 20.0),
        "friction_coefficient": (_number(0.0, 1.0), 0.0),
        "min_element_quality": (_number(0.0, 1.0), 0.05),
        "max_roughness": (_number(0.0, lo_open=True), 100.0),
        "bdm_solver": (_string(("ccx", "scipy")), None),  # None: by engine
        "remesh_wear_elements": (_number(0.0, lo_open=True), 3.0),
        "remesh_quality": (_number(0.0, 1.0), 0.6),
        "max_update_wear_elements": (_number(0.0, lo_open=True), 0.5),
        "engine": (_string(ENGINES), "condensed"),
        "rotating_increments": (_integer(MIN_ROTATING_INCREMENTS, 100_000), 120),
        "law": (_string(LAWS), "constant"),
        "reference_pressure_MPa": (_number(0.0, 1.0e5, lo_open=True, unit="MPa"), None),
        # n <= -1 would make p^(1 + n) grow without bound as the pressure falls to 0
        "pressure_exponent": (_number(-1.0, 5.0, lo_open=True), None),
        "pressure_table": (_table("pressure_MPa", "MPa", _FACTOR, x_lo=0.0), ()),
        "depth_table": (_table("depth_mm", "mm", _FACTOR, x_lo=0.0), ()),
    },
    "material": {
        "youngs_modulus_MPa": (_number(0.0, 1.0e7, lo_open=True, unit="MPa", least=1.0),
                               _REQUIRED),
        "poisson_ratio": (_number(0.0, 0.499), _REQUIRED),
        "wear_coefficient_mm3_per_Nm": (_number(0.0, 1.0, lo_open=True, unit="mm^3/(N m)",
                                                least=1.0e-12), None),
        "wear_coefficient_table": (_table("temperature_C", "C", _number(
            0.0, 1.0, lo_open=True, unit="mm^3/(N m)", least=1.0e-12), x_lo=-273.15), ()),
        "youngs_modulus_table": (_table("temperature_C", "C", _number(
            0.0, 1.0e7, lo_open=True, unit="MPa", least=1.0), x_lo=-273.15), ()),
        "root_strength_table": (_falling_table("cycles", "load cycles", _ROOT_STRESS,
                                               x_lo=1.0), ()),
        "root_strength_by_temperature": (_table("temperature_C", "C", _falling_table(
            "cycles", "load cycles", _ROOT_STRESS, x_lo=1.0), x_lo=-273.15), ()),
        "max_flank_temperature_C": (_number(-273.15, 1000.0, lo_open=True, unit="C"), None),
    },
    "operation": {
        "speed_rpm": (_number(0.0, 1.0e6, lo_open=True, unit="rpm"), _REQUIRED),
        "ambient_C": (_number(-60.0, 300.0, unit="C"), 20.0),
        "duty_cycle": (_number(0.0, 1.0, lo_open=True), 1.0),
        "housing": (_string(HOUSINGS), "open"),
        "housing_area_m2": (_number(0.0, 1.0e4, lo_open=True, unit="m^2"), None),
        "housing_resistance_K_m2_per_W": (_number(0.0, 10.0, unit="K m^2/W"), None),
        "friction_coefficient": (_number(0.0, 2.0), None),  # None: [wear]'s, if > 0
    },
}
# The gear takes the pinion's keys and one more: whether it wears. None (not given): it
# wears when its material has a wear coefficient. The pinion always wears.
SCHEMA["gear"] = {**SCHEMA["pinion"], "wears": (_boolean, None)}
TOP_LEVEL = ("name", "pair", "pinion", "gear", "load", "rack", "mesh", "wear", "materials",
             "operation")
REQUIRED_SECTIONS = ("pair", "pinion", "gear", "load")


def _fail(where: str, key: str, message: str) -> InputError:
    return InputError(f"{where}: {key} {message}")


def _section(where: str, prefix: str, table: Any, schema: Mapping[str, tuple[Checker, Any]],
             *, partial: bool = False) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _fail(where, f"[{prefix}]", "must be a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise _fail(where, f"{prefix}.{key_text(unknown[0])}",
                    f"is not a known key; allowed: {', '.join(schema)}")
    out: dict[str, Any] = {}
    for key, (check, default) in schema.items():
        if key in table:
            try:
                out[key] = check(table[key])
            except ValueError as err:
                raise _fail(where, f"{prefix}.{key}", str(err)) from None
        elif default is _REQUIRED and not partial:
            raise _fail(where, f"{prefix}.{key}", "is missing (required)")
        elif default is not _REQUIRED:
            out[key] = default
    return out


def _materials(where: str, table: Any) -> dict[str, Material]:
    library = dict(BUILTIN_MATERIALS)
    if table is None:
        return library
    if not isinstance(table, dict):
        raise _fail(where, "[materials]", "must be a table of [materials.NAME] tables")
    for name, props in table.items():
        base = library.get(name)
        values = _section(where, f"materials.{key_text(name)}", props, SCHEMA["material"],
                          partial=base is not None)
        if base is not None:
            library[name] = replace(base, **{k: v for k, v in values.items() if k in props})
        else:
            library[name] = Material(name, **values)
    return library


def _gear_wears(where: str, wears: bool | None, material: Material) -> bool:
    """Whether the gear wears: as ``[gear] wears`` says, else when its material has a wear
    coefficient. ``wears = false`` keeps it unworn even with a coefficient (a pinion-only
    run of a polymer pair); ``wears = true`` needs the coefficient."""
    has_kw = material.wear_coefficient_mm3_per_Nm is not None
    if wears is None:
        return has_kw
    if wears and not has_kw:
        table = f"materials.{key_text(material.name)}"
        raise _fail(where, f"{table}.wear_coefficient_mm3_per_Nm",
                    f"is needed: [gear] wears = true, so the wear of the {quoted(material.name)}"
                    f" gear is computed; set it under [{table}], or remove gear.wears")
    return wears


def _case_name(where: str, data: Mapping[str, Any]) -> str:
    """The case's name, after checking the top level's keys and required sections."""
    unknown = sorted(set(data) - set(TOP_LEVEL))
    if unknown:
        raise _fail(where, key_text(unknown[0]), "is not a known key or section; allowed: "
                    f"{', '.join(TOP_LEVEL)}")
    for sec in REQUIRED_SECTIONS:
        if sec not in data:
            raise _fail(where, f"[{sec}]", "section is missing (required)")
    if "name" not in data:
        raise _fail(where, "name", "is missing (required)")
    try:
        name = _string()(data["name"])
    except ValueError as err:
        raise _fail(where, "name", str(err)) from None
    if not name.isprintable():  # it heads the printed summaries and a line of every deck
        raise _fail(where, "name", f"= {quoted(name)} must be one line of printable "
                    "characters")
    return name


def _mesh_section(where: str, data: Mapping[str, Any], module_mm: float) -> dict:
    """[mesh] with the sizes not given scaled with the module (0.045 and 1 mm at the
    seed's m = 2.5 mm)."""
    mesh_table = data.get("mesh", {})
    mesh = _section(where, "mesh", mesh_table, SCHEMA["mesh"])
    if isinstance(mesh_table, dict):
        for key, per_module in MESH_SIZES_PER_MODULE:
            if key not in mesh_table:
                mesh[key] = per_module * module_mm
    if mesh["contact_size_mm"] > mesh["global_size_mm"]:
        raise _fail(where, "mesh.contact_size_mm",
                    f"({mesh['contact_size_mm']:g}) must not exceed mesh.global_size_mm "
                    f"({mesh['global_size_mm']:g})")
    return mesh


def _wear_section(where: str, data: Mapping[str, Any], cycles: int | None) -> dict:
    """[wear] with the engine's default quadrature; fixed cycle increments must divide
    the case's cycles."""
    wear = _section(where, "wear", data.get("wear", {}), SCHEMA["wear"])
    if wear["quadrature"] is None:
        wear["quadrature"] = DEFAULT_QUADRATURE[wear["engine"]]
    if wear["bdm_solver"] is None:
        wear["bdm_solver"] = DEFAULT_BDM[wear["engine"]]
    if wear["band_step_fraction"] is None:
        wear["band_step_fraction"] = DEFAULT_BAND_STEP[wear["engine"]]
    for dn in wear["cycle_increments"]:
        if cycles is not None and cycles % dn:
            raise _fail(where, "wear.cycle_increments",
                        f"contains {dn}, which does not divide load.cycles = {cycles}: "
                        "use a divisor of the cycles (a fixed cycle increment)")
    return wear


def _chosen_materials(where: str, data: Mapping[str, Any], pin: dict, gear: dict
                      ) -> dict[str, Material]:
    """The pinion's and gear's materials from the built-in and the case's own library."""
    library = _materials(where, data.get("materials"))
    chosen = {}
    for role, spec in (("pinion", pin), ("gear", gear)):
        if spec["material"] not in library:
            raise _fail(where, f"{role}.material", f"= {shown(spec['material'])} is not "
                        f"known; built in: {', '.join(BUILTIN_MATERIALS)}, or define "
                        f"[materials.{key_text(spec['material'])}]")
        chosen[role] = library[spec["material"]]
    return chosen


def _pinion_wears(where: str, material: Material) -> None:
    """The pinion needs a wear coefficient (its wear is what is computed)."""
    if material.wear_coefficient_mm3_per_Nm is None:
        raise _fail(where, f"materials.{key_text(material.name)}"
                    ".wear_coefficient_mm3_per_Nm",
                    "is needed: the pinion is the gear whose wear is computed")


def _operation(where: str, data: Mapping[str, Any], friction: float
               ) -> OperatingConditions | None:
    """[operation], with its friction coefficient from [wear] when not given there."""
    if "operation" not in data:
        return None
    op = _section(where, "operation", data["operation"], SCHEMA["operation"])
    if op["friction_coefficient"] is None:
        if friction <= 0.0:
            raise _fail(where, "operation.friction_coefficient", "is missing: the VDI 2736 "
                        "tooth temperatures need the flank friction coefficient (e.g. 0.2 "
                        "to 0.3 for dry POM against steel); give it, or wear.friction_"
                        "coefficient")
        op["friction_coefficient"] = friction
    conditions = OperatingConditions(**op)
    if conditions.resistance_K_m2_per_W > 0.0 and op["housing_area_m2"] is None:
        raise _fail(where, "operation.housing_area_m2", f"is missing: a {op['housing']} "
                    f"housing (R_G = {conditions.resistance_K_m2_per_W:g} K m^2/W) gives its "
                    "heat off through its area; give the area in m^2, or housing = \"open\" "
                    "without housing_resistance_K_m2_per_W")
    return conditions


def _root_curve_at(where: str, material: Material, root_C: float | None, body: str
                   ) -> tuple[tuple[float, float], ...]:
    """The root fatigue curve at the gear's root temperature from the material's curves
    by temperature: at each load cycle count of either bracketing curve, the stress
    linear in the temperature (each curve log-log in the cycles between its rows)."""
    name = f"materials.{key_text(material.name)}.root_strength_by_temperature"
    if material.root_strength_table:
        raise _fail(where, name, "and root_strength_table are both given: give one")
    if root_C is None:
        raise _fail(where, name, "needs [operation] (speed_rpm at least): the curves are "
                    "read at the VDI 2736 root temperature of the operating conditions")
    temps = [row[0] for row in material.root_strength_by_temperature]
    if not temps[0] <= root_C <= temps[-1]:
        raise _fail(where, name, f"does not reach the {body}'s VDI 2736 root temperature "
                    f"{root_C:.1f} C (the curves span {temps[0]:g} to {temps[-1]:g} C); "
                    "add a curve or change [operation]")
    k = max(1, next(i for i, t in enumerate(temps) if t >= root_C))
    (t0, c0), (t1, c1) = material.root_strength_by_temperature[k - 1:k + 1]
    w = (root_C - t0) / (t1 - t0)
    cycles = sorted({n for n, _ in (*c0, *c1)})
    return tuple((n, (1.0 - w) * _log_log(c0, n) + w * _log_log(c1, n)) for n in cycles)


def _log_log(table: tuple[tuple[float, float], ...], cycles: float) -> float:
    """A (cycles, stress) table's stress at ``cycles``, log-log between rows, its first
    segment extended before it and its last stress kept after it (the reading
    standards/strength.RootStrength gives the table)."""
    x = math.log10(cycles)
    logs = [(math.log10(n), math.log10(v)) for n, v in table]
    if x >= logs[-1][0]:
        return table[-1][1]
    k = max(1, next(i for i, (n, _) in enumerate(logs) if n > x))
    (n0, v0), (n1, v1) = logs[k - 1], logs[k]
    return 10 ** (v0 + (v1 - v0) * (x - n0) / (n1 - n0))


def _at_temperature(where: str, material: Material, temperature_C: float | None,
                    body: str, root_C: float | None = None) -> Material:
    """The material with its tables taken at the gear's flank temperature, its root
    curves at the root temperature (a metal's are refused: VDI 2736 rates the plastic
    gears' temperatures only)."""
    changes = {}
    for key in ("root_strength_table", "root_strength_by_temperature"):
        if getattr(material, key) and not is_plastic(material.youngs_modulus_MPa):
            raise _fail(where, f"materials.{key_text(material.name)}.{key}",
                        f"is set for the {body}'s {quoted(material.name)}, a metal (E >= 20 "
                        "GPa): the root of a metal gear is not rated here (its root stress "
                        "is far below its strength); remove the table")
    if material.root_strength_by_temperature:
        changes["root_strength_table"] = _root_curve_at(where, material, root_C, body)
    for key, constant in (("wear_coefficient_table", "wear_coefficient_mm3_per_Nm"),
                          ("youngs_modulus_table", "youngs_modulus_MPa")):
        table = getattr(material, key)
        if not table:
            continue
        name = f"materials.{key_text(material.name)}.{key}"
        if not is_plastic(material.youngs_modulus_MPa):
            raise _fail(where, name, f"is set for the {body}'s {quoted(material.name)}, a "
                        "metal (E >= 20 GPa): VDI 2736 gives no temperature of a metal gear "
                        "to read it at; remove the table")
        if temperature_C is None:
            raise _fail(where, name, "needs [operation] (speed_rpm at least): the table "
                        "is read at the VDI 2736 flank temperature of the operating "
                        "conditions")
        try:
            changes[constant] = at_temperature(table, temperature_C, f"the {body}'s flank")
        except ValueError as err:
            raise _fail(where, name, str(err)) from None
    return replace(material, **changes)


def _materials_at_operation(where: str, op: OperatingConditions | None, pair: PairSpec,
                            chosen: dict[str, Material], torque_Nm: float,
                            face_width_mm: float
                            ) -> tuple[dict[str, Material], tuple[ToothTemperatures, ...]]:
    """Both gears' materials at their flank temperatures, and the temperatures (none
    without [operation]). Temperatures are computed with the tables' room values
    irrelevant: VDI 2736 Part 2's temperature needs no modulus, only which pair it is."""
    temps: dict[str, ToothTemperatures] = {}
    if op is not None and pair.helix_angle_deg != 0.0:
        raise _fail(where, "operation", "is given with pair.helix_angle_deg = "
                    f"{pair.helix_angle_deg:g}: VDI 2736 Part 2's temperatures are built for "
                    "spur pairs only; remove [operation] (the materials at their room "
                    "values) or set helix_angle_deg = 0")
    if op is not None:
        kind = pair_kind(chosen["pinion"].youngs_modulus_MPa,
                         chosen["gear"].youngs_modulus_MPa)
        temps = tooth_temperatures(op, pair_geometry(pair), torque_Nm, face_width_mm, kind)
    out = {}
    for role, material in chosen.items():
        t = temps[role].flank_C if role in temps else None
        root = temps[role].root_C if role in temps else None
        out[role] = _at_temperature(where, material, t, role, root)
    rated = tuple(t for role, t in temps.items()
                  if is_plastic(chosen[role].youngs_modulus_MPa))
    return out, rated


def _wear_law(where: str, wear: dict) -> WearLaw:
    """The [wear] law's keys, taken out of ``wear``, as a WearLaw; keys of another law
    than the one chosen are refused (they would be silently ignored)."""
    keys = ("reference_pressure_MPa", "pressure_exponent", "pressure_table", "depth_table")
    given = {k: wear.pop(k) for k in keys}
    law = wear.pop("law")
    needs = {"pressure_power": ("reference_pressure_MPa", "pressure_exponent"),
             "pressure_table": ("pressure_table",), "constant": ()}[law]
    for key in needs:
        if given[key] in (None, ()):
            raise _fail(where, f"wear.{key}", f"is missing: law = \"{law}\" needs "
                        f"{' and '.join(needs)}")
    for key in ("reference_pressure_MPa", "pressure_exponent", "pressure_table"):
        if given[key] not in (None, ()) and key not in needs:
            raise _fail(where, f"wear.{key}", f"belongs to another law than "
                        f"law = \"{law}\"; set law = \"pressure_power\" (p_ref, n) or "
                        "\"pressure_table\", or remove the key")
    table = given["depth_table"]
    if table and table[0][0] != 0.0:
        raise _fail(where, "wear.depth_table", f"must start at depth 0 (the original "
                    f"flank), got {table[0][0]:g} mm")
    return WearLaw(law=law, reference_pressure_MPa=given["reference_pressure_MPa"],
                   pressure_exponent=given["pressure_exponent"] or 0.0,
                   pressure_table=given["pressure_table"], depth_table=table)


def _gear_spec(where: str, name: str, keys: dict[str, Any]) -> GearSpec:
    """A gear's GearSpec from its checked section; a tip relief's start is a diameter or
    a roll length, not both, and means nothing without a relief."""
    starts = [k for k in ("tip_relief_start_diameter_mm", "tip_relief_start_roll_mm")
              if keys[k] is not None]
    if len(starts) == 2:
        raise _fail(where, f"{name}.tip_relief_start_roll_mm", "is given beside "
                    "tip_relief_start_diameter_mm: the relief starts at one place; keep one")
    if starts and keys["tip_relief_um"] == 0.0:
        raise _fail(where, f"{name}.{starts[0]}", "is given without tip_relief_um: there is "
                    "no relief to start; set tip_relief_um or remove the key")
    return GearSpec(keys["teeth"], keys["profile_shift"], keys["tooth_thinning_mm"],
                    keys["tip_edge_radius_mm"], 1.0e-3 * keys["tip_relief_um"],
                    keys["tip_relief_start_diameter_mm"], keys["tip_relief_start_roll_mm"],
                    keys["tip_relief_shape"])


def parse_case(data: Mapping[str, Any], where: str = "case") -> Case:
    """Check a case given as a mapping (as tomllib returns it) and build the Case."""
    name = _case_name(where, data)
    pair = _section(where, "pair", data["pair"], SCHEMA["pair"])
    if isinstance(data["pinion"], dict) and "wears" in data["pinion"]:
        raise _fail(where, "pinion.wears", "is not a key of [pinion]: the pinion always "
                    "wears (its wear is what is computed); remove it, and set [gear] wears "
                    "to choose whether the gear wears too")
    pin = _section(where, "pinion", data["pinion"], SCHEMA["pinion"])
    gear = _section(where, "gear", data["gear"], SCHEMA["gear"])
    load = _section(where, "load", data["load"], SCHEMA["load"])
    rack = _section(where, "rack", data.get("rack", {}), SCHEMA["rack"])
    mesh = _mesh_section(where, data, pair["module_mm"])
    wear = _wear_section(where, data, load["cycles"])
    wear["law"] = _wear_law(where, wear)
    operation = _operation(where, data, wear["friction_coefficient"])
    chosen = _chosen_materials(where, data, pin, gear)
    pair_spec = PairSpec(
        module_mm=pair["module_mm"],
        pressure_angle_deg=pair["pressure_angle_deg"],
        pinion=_gear_spec(where, "pinion", pin),
        gear=_gear_spec(where, "gear", gear),
        rack=BasicRack(rack["addendum_coefficient"], rack["dedendum_coefficient"],
                       rack["root_radius_coefficient"]),
        center_distance_mm=pair["center_distance_mm"],
        helix_angle_deg=pair["helix_angle_deg"],
    )
    chosen, temperatures = _materials_at_operation(where, operation, pair_spec, chosen,
                                                   load["torque_Nm"], pair["face_width_mm"])
    _pinion_wears(where, chosen["pinion"])
    gear_wears = _gear_wears(where, gear["wears"], chosen["gear"])
    if gear_wears and wear["rigid_master"] == "yes":
        raise _fail(where, "wear.rigid_master", "= \"yes\", but the gear wears: a rigid gear "
                    "has no mesh to wear; remove the key (a wearing gear is elastic) or set "
                    "[gear] wears = false")
    case = Case(
        name=name, source=None, pair=pair_spec, face_width_mm=pair["face_width_mm"],
        pinion_material=chosen["pinion"], gear_material=chosen["gear"],
        torque_Nm=load["torque_Nm"], cycles=load["cycles"], mesh=MeshSettings(**mesh),
        wear=WearSettings(**wear), gear_wears=gear_wears, operation=operation,
        temperatures=temperatures,
        face=FaceSpec(1.0e-3 * pair["misalignment_um"], 1.0e-3 * pin["lead_crowning_um"],
                      1.0e-3 * gear["lead_crowning_um"]),
    )
    check_engine(case, where)
    return case


def check_engine(case: Case, where: str = "case") -> None:
    """Refuse what an engine does not model: the condensed one solves plane strain only;
    the rotating one turns a rigid gear through the mesh in plane strain, with a master
    surface of the gear's flanks only."""
    if case.wear.engine == "condensed" and case.mesh.slab_thickness_mm > 0.0:
        raise _fail(where, "wear.engine", "= \"condensed\" is set together with "
                    "mesh.slab_thickness_mm: the condensed engine solves in plane strain only "
                    "(the slab is the same plane-strain problem); remove the slab or use "
                    "engine = \"positions\"")
    if case.wear.engine != "rotating":
        return
    why = None
    if case.gear_wears:
        why = ("the gear wears, and the rotating engine needs a rigid gear (it has no slide "
               "of the gear flank); use engine = \"positions\" or set [gear] wears = false")
    elif not case.master_is_rigid():
        why = ("the gear is elastic (wear.rigid_master, or E_gear < "
               f"{case.wear.rigid_modulus_ratio:g} E_pinion), and the rotating engine "
               "needs a rigid gear; use engine = \"positions\" or rigid_master = \"yes\"")
    elif case.mesh.slab_thickness_mm > 0.0:
        why = ("is set together with mesh.slab_thickness_mm: the rotating engine solves in "
               "plane strain only; remove the slab")
    elif case.pair.gear.tip_edge_radius_mm > 0.0:
        why = ("is set together with a rounded gear tip (gear.tip_edge_radius_mm): its master "
               "surface is the gear's flank without the tip (the tip land made pressure "
               "spikes at the sharp corner), untried with a rounded one; use "
               "engine = \"positions\"")
    if why:
        raise _fail(where, "wear.engine", f"= \"rotating\": {why}")


def cycle_increment_form(text: str | int, what: str = "--dN") -> tuple[str, int]:
    """The form of a cycle increment as written: ("auto", 0), ("fraction", k) for N/k
    (N alone is N/1) or ("cycles", n) for a whole number (``1e6`` and ``250000.0`` are
    whole; ``1.5`` is not); checked before any case is known, so a sweep file's dN list
    is refused before anything runs."""
    text = str(text).replace("_", "").strip()
    upper = text.upper()
    try:
        if upper == "AUTO":
            return "auto", 0
        if upper == "N":
            return "fraction", 1
        if upper.startswith("N/"):
            k = int(upper[2:])
            if not 1 <= k <= TOML_INT_MAX:
                raise ValueError
            return "fraction", k
        try:
            n = int(text)
        except ValueError:
            value = float(text)  # a whole number written as 1e6 or 250000.0
            if not value.is_integer():  # 1.5, nan, inf
                raise ValueError from None
            n = int(value)
        if abs(n) > TOML_INT_MAX:
            raise ValueError
        return "cycles", n
    except ValueError:
        raise InputError(f"{what} {shown(text, 40)}: give a whole number of cycles, N, N/k "
                         "or auto") from None


def parse_cycle_increment(text: str | int, cycles: int | None, what: str = "--dN"
                          ) -> int | None:
    """A cycle increment for a case of ``cycles`` load cycles: a whole number, N, N/k (a
    k-th of the cycles) or auto (None, chosen per update by the run). Only auto does
    without the case's cycles (a case for `gearwear life` need not give them)."""
    form, n = cycle_increment_form(text, what)
    text = str(text).strip()
    if form == "auto":
        return None
    if cycles is None:
        raise InputError(f"{what} {text}: load.cycles is missing, and a cycle increment "
                         "other than auto needs the load cycles; give load.cycles or auto")
    dn = cycles // n if form == "fraction" else n
    if dn < 1 or cycles % dn:
        raise InputError(f"{what} {text}: the cycle increment must divide the case's cycles "
                         f"({cycles:,}); e.g. {cycles // 10:,} (N/10)")
    return dn


def read_toml(path: Path, what: str, not_found: str) -> dict[str, Any]:
    """A TOML file's data. Every way it cannot be read is an InputError that starts with
    ``what`` (e.g. ``case file cases/x.toml``): not there (``not_found``, the whole
    message), a folder, unreadable, not UTF-8, not TOML, nested past Python's recursion
    limit, an integer past the 4300 digits Python converts."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(not_found) from None
    except IsADirectoryError:
        raise InputError(f"{what}: is a folder, not a file") from None
    except (OSError, ValueError) as err:  # ValueError: a NUL character in the path
        raise InputError(f"{what}: cannot be read ({getattr(err, 'strerror', None) or err})"
                         ) from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise InputError(f"{what}: cannot be read: not UTF-8 text ({err.reason} at byte "
                         f"{err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{what}: not valid TOML ({err})") from None
    except RecursionError:
        raise InputError(f"{what}: not valid TOML here: arrays or inline tables nested "
                         "too deep") from None
    except ValueError:  # int() of a literal past sys.get_int_max_str_digits()
        raise InputError(f"{what}: not valid TOML: an integer of more than 4300 digits "
                         "(TOML's integers are 64-bit)") from None


def load_case(path: str | Path) -> Case:
    """Read and check a TOML case file."""
    p = Path(path)
    hint = (f"case file {p}: not found (give the path of a .toml case, e.g. "
            "cases/seed_pom_steel.toml)")
    if not p.is_file():
        raise InputError(f"case file {p}: is a folder, not a file" if p.is_dir() else hint)
    data = read_toml(p, f"case file {p}", hint)
    case = parse_case(data, where=str(p))
    return Case(**{**case.__dict__, "source": p})
