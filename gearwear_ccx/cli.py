"""The ``gearwear`` command line: batch-friendly, one-line errors, exit 0 only on success."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from dataclasses import asdict, is_dataclass, replace
from pathlib import Path

import click

from .common.errors import GearwearError, InputError, one_line
from .common.version import __version__
from .gear.geometry import PairGeometry, pair_geometry
from .inputs.case import Case, cycle_increment_form, load_case, parse_cycle_increment, shown


def _fail(err: GearwearError) -> None:
    click.echo(f"gearwear: error: {one_line(err)}", err=True)
    sys.exit(err.exit_status)


class _OneLineError(click.ClickException):
    """click's usage errors (a bad option value, a missing argument) shown as every other
    error is: one line, ``gearwear: error: ...``, naming the option and the help to read;
    the exit status stays click's (2)."""

    def __init__(self, err: click.ClickException) -> None:
        ctx = getattr(err, "ctx", None)
        super().__init__(one_line(err.format_message())
                         + (f" (see `{ctx.command_path} --help`)" if ctx else ""))
        self.exit_code = err.exit_code

    def show(self, file=None) -> None:
        click.echo(f"gearwear: error: {self.format_message()}", err=True)


class _Finite(click.FloatRange):
    """A float option in a range that refuses nan, which passes every comparison (click's
    FloatRange(0.002, 0.5) takes it), and inf."""

    name = "float"

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return rv


class _Commands(click.Group):
    """The command group, whose commands' usage errors come on one line (_OneLineError);
    `gearwear` alone still prints the help."""

    @staticmethod
    def _one_line(call, *args, **kwargs):
        try:
            return call(*args, **kwargs)
        except (_OneLineError, click.exceptions.NoArgsIsHelpError):
            raise
        except click.ClickException as err:
            raise _OneLineError(err) from None

    def make_context(self, *args, **kwargs):
        return self._one_line(super().make_context, *args, **kwargs)

    def invoke(self, ctx):
        return self._one_line(super().invoke, ctx)


def _load(case_path: str) -> tuple[Case, PairGeometry]:
    case = load_case(case_path)
    return case, pair_geometry(case.pair)


def prepare_output_dir(path: str | Path) -> Path:
    """Create the output folder or say why it cannot be used."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a folder; give a folder path")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"--out {out}: cannot create the folder ({err.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"--out {out}: no write permission; choose another folder")
    return out


def _summary_lines(case: Case, geo: PairGeometry) -> list[str]:
    p1, p2 = geo.pinion, geo.gear
    loa = geo.line_of_action
    lines = [
        f"case {case.name}: m = {case.pair.module_mm:g} mm, z = {p1.teeth}/{p2.teeth}, "
        f"x = {p1.profile_shift:g}/{p2.profile_shift:g}, b = {case.face_width_mm:g} mm",
        f"center distance {geo.center_distance_mm:.4f} mm, working pressure angle "
        f"{math.degrees(geo.working_pressure_angle_rad):.4f} deg, contact ratio "
        f"{geo.contact_ratio:.4f}",
        f"pinion: r_b {p1.base_radius_mm:.4f}, r_w {geo.working_radius_pinion_mm:.4f}, "
        f"r_a {p1.tip_radius_mm:.4f}, r_f {p1.root_radius_mm:.4f}, r_form "
        f"{p1.form_radius_mm:.4f} mm, s_a {p1.tip_thickness_mm:.4f} mm",
        f"gear:   r_b {p2.base_radius_mm:.4f}, r_w {geo.working_radius_gear_mm:.4f}, "
        f"r_a {p2.tip_radius_mm:.4f}, r_f {p2.root_radius_mm:.4f}, r_form "
        f"{p2.form_radius_mm:.4f} mm, s_a {p2.tip_thickness_mm:.4f} mm",
        "path of contact (g from T1, mm): " + ", ".join(
            f"{k} {v:.4f}" for k, v in loa.as_dict().items()),
    ]
    if geo.helix_angle_rad:
        lines.insert(1, f"helix {math.degrees(geo.helix_angle_rad):g} deg (base "
                     f"{math.degrees(geo.base_helix_angle_rad):.4f} deg): the transverse "
                     f"section's module {p1.module_mm:.4f} mm, pressure angle "
                     f"{math.degrees(p1.pressure_angle_rad):.4f} deg, shifts "
                     f"{p1.profile_shift:g}/{p2.profile_shift:g}; overlap ratio "
                     f"{geo.overlap_ratio(case.face_width_mm):.4f} (contact ratio below: "
                     "transverse)")
    for name, gear in (("pinion", p1), ("gear", p2)):
        relief = gear.tip_relief
        if relief is not None:
            lines.append(
                f"{name} tip relief: C_a {1e3 * relief.amount_mm:g} um ({relief.shape} in "
                f"the roll length) from d {2.0 * relief.start_radius_mm:.4f} mm (roll "
                f"length {float(relief.roll_mm(relief.start_radius_mm)):.4f} mm) to the tip")
    lines += [f"warning: {w}" for w in geo.warnings]
    return lines


def _gear_fields(gear) -> dict:
    """A GearGeometry's fields for JSON (its tip relief as a mapping)."""
    return {k: (asdict(v) if is_dataclass(v) else v) for k, v in gear.__dict__.items()
            if k != "rack"}


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gearwear")
def main() -> None:
    """Wear of polymer spur gears with CalculiX, compared with VDI 2736."""


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the derived geometry as JSON.")
def geometry(case_path: str, as_json: bool) -> None:
    """Print the pair's derived geometry: radii, path of contact A..E, contact ratio."""
    try:
        case, geo = _load(case_path)
    except GearwearError as err:
        _fail(err)
    if as_json:
        data = {
            "case": case.name,
            "center_distance_mm": geo.center_distance_mm,
            "working_pressure_angle_deg": math.degrees(geo.working_pressure_angle_rad),
            "contact_ratio": geo.contact_ratio,
            "line_of_action_mm": geo.line_of_action.as_dict(),
            "pinion": _gear_fields(geo.pinion),
            "gear": _gear_fields(geo.gear),
            "warnings": list(geo.warnings),
        }
        click.echo(json.dumps(data, indent=2))
    else:
        for line in _summary_lines(case, geo):
            click.echo(line)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Folder for face.csv, face.json and face.png.")
@click.option("--ccx", "ccx_path", type=click.Path(dir_okay=False),
              help="The ccx executable (default: $CCX, then ccx on PATH).")
@click.option("--quiet", is_flag=True, help="Print the result only.")
@click.option("--run-in", "run_in", is_flag=True,
              help="Also run the even face's life to 0.1 module (DIR/life) and follow how "
                   "the wear evens the sections' load over it (face_life.csv, .png).")
@click.option("--jobs", default=2, show_default=True, type=click.IntRange(1, 256),
              help="With --run-in: ccx processes of the life.")
@click.option("--resume", is_flag=True, help="With --run-in: continue a killed life.")
def face(case_path: str, out_dir: str, ccx_path: str | None, quiet: bool, run_in: bool,
         jobs: int, resume: bool) -> None:
    """The unworn pair's load across the face width under [pair] misalignment_um and
    lead_crowning_um, and along a helical pair's contact lines (helix_angle_deg): K_Hbeta
    along the path against ISO 6336-1."""
    from .ccx.solver import find_ccx
    from .run.wear_loop import RunOptions
    from .studies.face import face_lines, run_face

    opts = RunOptions(cycle_increment=None, jobs=jobs, resume=resume) if run_in else None
    with _reporter(quiet, False) as progress:
        try:
            case, _ = _load(case_path)
            out = prepare_output_dir(out_dir)
            summary = run_face(case, out, find_ccx(ccx_path, os.environ), progress, opts)
        except GearwearError as err:
            progress.run_finished()
            _fail(err)
    click.echo(f"wrote {out / 'face.csv'}, {out / 'face.json'}, {out / 'face.png'}")
    for line in face_lines(summary):
        click.echo(line)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
              help="Write one row per point along the path of contact and flank (column "
                   "body: pinion, or gear when the gear wears).")
@click.option("--points", default=201, show_default=True, type=click.IntRange(5, 100000),
              help="Number of points from A to E (B, C, D are added).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Write a PNG of the wear along the path of contact.")
def vdi(case_path: str, csv_path: str | None, points: int, plot_path: str | None) -> None:
    """VDI 2736 local wear along the pinion flank (and the gear's when it wears), mean
    wear; ISO 6336-3 / VDI 2736-2 nominal root stresses of both gears."""
    from .standards.root_stress import root_stress_lines
    from .standards.vdi2736 import profiles_table, vdi_wear
    from .studies.failure import vdi_root_lines

    try:
        case, geo = _load(case_path)
        case.spur_only("vdi")
        res = vdi_wear(case, points, geo)
        gear = vdi_wear(case, points, geo, body="gear") if case.gear_wears else None
        table = profiles_table([res] if gear is None else [res, gear])
        if csv_path:
            prepare_output_dir(Path(csv_path).resolve().parent)
            table.to_csv(csv_path, index=False, float_format="%.9g")
        if plot_path:
            from .views.plots import plot_vdi_wear

            prepare_output_dir(Path(plot_path).resolve().parent)
            plot_vdi_wear(res, geo, plot_path, title=f"{case.name}: VDI 2736 wear", gear=gear)
    except GearwearError as err:
        _fail(err)
    loa = geo.line_of_action
    points_ace = (("A", loa.g_A_mm), ("C", loa.g_C_mm), ("E", loa.g_E_mm))
    who = "pinion " if gear is not None else ""
    click.echo(f"{case.name}: F_n = {res.normal_force_N:.2f} N, b = {res.face_width_mm:g} mm, "
               f"N_L = {res.cycles:,}, k_w = {case.pinion_material.wear_coefficient_mm3_per_Nm:g}"
               " mm^3/(N m)")
    click.echo(f"path of contact A..E: g = {loa.g_A_mm:.4f} .. {loa.g_E_mm:.4f} mm "
               f"(C at {loa.g_C_mm:.4f} mm), pinion radius {geo.pinion_radius_at(loa.g_A_mm):.4f}"
               f" .. {geo.pinion_radius_at(loa.g_E_mm):.4f} mm")
    click.echo(f"{who}local wear (one pair, eq. 7): " + ", ".join(
        f"{k} {float(res.wear_at_g(g)[()]):.5f} mm" for k, g in points_ace))
    click.echo(f"{who}mean wear W_m = {res.mean_wear_mm:.5f} mm (H_V = "
               f"{res.tooth_loss_degree:.5f}, l_Fl = {res.flank_length_mm:.4f} mm)")
    gm = case.gear_material
    if gear is None:
        why = ("[gear] wears = false" if gm.wear_coefficient_mm3_per_Nm is not None
               else f"{gm.name} has no wear_coefficient_mm3_per_Nm")
        click.echo(f"gear: does not wear ({why})")
    else:
        n2 = f"{gear.cycles:,.0f}" if float(gear.cycles).is_integer() else f"{gear.cycles:,.2f}"
        click.echo(f"gear wears too: N_L2 = N z1/z2 = {n2}, k_w = "
                   f"{gm.wear_coefficient_mm3_per_Nm:g} mm^3/(N m), gear radius "
                   f"{geo.gear_radius_at(loa.g_A_mm):.4f} (A, tip) .. "
                   f"{geo.gear_radius_at(loa.g_E_mm):.4f} (E) mm")
        click.echo("gear local wear (one pair, eq. 7): " + ", ".join(
            f"{k} {float(gear.wear_at_g(g)[()]):.5f} mm" for k, g in points_ace))
        click.echo(f"gear mean wear W_m = {gear.mean_wear_mm:.5f} mm (l_Fl = "
                   f"{gear.flank_length_mm:.4f} mm)")
    for line in [*root_stress_lines(case, geo), *vdi_root_lines(case, geo),
                 *_operation_lines(case)]:
        click.echo(line)
    if csv_path:
        click.echo(f"wrote {csv_path} ({len(table)} rows)")


def _operation_lines(case: Case) -> list[str]:
    """The wear law, and the VDI 2736 Part 2 temperatures under [operation]."""
    lines = []
    if not case.wear.law.is_constant:
        lines.append(f"wear law: {case.wear.law.describe()} (applied to the VDI lines too)")
    op = case.operation
    if op is None:
        return lines
    lines.append(f"operation: {op.speed_rpm:g} rpm, ambient {op.ambient_C:g} C, ED "
                 f"{op.duty_cycle:g}, {op.housing.replace('_', ' ')} housing (R_G "
                 f"{op.resistance_K_m2_per_W:g} K m^2/W), mu {op.friction_coefficient:g}")
    for t in case.temperatures:
        lines.append(f"VDI 2736-2 {t.body} ({t.kind}): flank {t.flank_C:.1f} C, root "
                     f"{t.root_C:.1f} C (power loss {t.power_loss_W:.2f} W, v_t "
                     f"{t.pitch_line_speed_m_per_s:.3f} m/s)")
    for role, m in (("pinion", case.pinion_material), ("gear", case.gear_material)):
        if m.wear_coefficient_table or m.youngs_modulus_table:
            kw = m.wear_coefficient_mm3_per_Nm
            lines.append(f"{role} {m.name} at its flank temperature: E = "
                         f"{m.youngs_modulus_MPa:g} MPa"
                         + (f", k_w = {kw:g} mm^3/(N m)" if kw is not None else ""))
    return lines


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Folder for mesh.inp, mesh.vtu and mesh.png.")
@click.option("--roll", "roll_rad", default=0.0, show_default=True, type=_Finite(),
              help="Pinion roll angle in rad (0: reference flanks touch at the pitch point).")
@click.option("--no-plot", is_flag=True, help="Skip the PNG picture.")
@click.option("--allow-large", is_flag=True,
              help="Mesh even past [mesh] max_elements (a machine that can take it).")
def mesh(case_path: str, out_dir: str, roll_rad: float, no_plot: bool,
         allow_large: bool) -> None:
    """Mesh both gear sectors with gmsh; write CalculiX .inp, .vtu and a picture."""
    from .ccx.deck import write_mesh_inp
    from .model.mesh import mesh_pair, write_vtu
    from .model.sizing import check_size

    try:
        case, geo = _load(case_path)
        check_size(case, allow_large)
        out = prepare_output_dir(out_dir)
        pm = mesh_pair(case, roll_rad, geo)
        write_mesh_inp(pm, case.name, out / "mesh.inp")
        write_vtu(pm, out / "mesh.vtu")
        if not no_plot:
            from .views.plots import plot_pair_mesh

            plot_pair_mesh(pm, geo, out / "mesh.png", title=f"{case.name}: mesh")
    except GearwearError as err:
        _fail(err)
    c = pm.counts()
    click.echo(f"{case.name}: meshed in {pm.mesh_time_s:.2f} s: {c['elements']} elements, "
               f"{c['nodes']} nodes (pinion {c['pinion_elements']} / {c['pinion_nodes']}, "
               f"gear {c['gear_elements']} / {c['gear_nodes']})")
    for note in pm.notes:
        click.echo(f"note: {note}")
    click.echo(f"wrote {out / 'mesh.inp'}, {out / 'mesh.vtu'}"
               + ("" if no_plot else f", {out / 'mesh.png'}"))


def parse_dn(values: tuple[str, ...], case: Case) -> tuple[int | None, ...]:
    """--dN values: whole numbers, N (all the case's cycles in one update), N/k (a k-th of
    them) or auto (None: chosen per update)."""
    cycles = case.load_cycles("run")
    return tuple(parse_cycle_increment(v, cycles, "--dN") for v in values)


_LOOP_OPTIONS = (
    click.option("--tolerance", default=0.02, show_default=True,
                 type=_Finite(0.002, 0.5),
                 help="--dN auto: relative error of the final wear profile to aim at."),
    click.option("--jobs", default=2, show_default=True, type=click.IntRange(1, 256),
                 help="ccx processes running positions in parallel."),
    click.option("--threads", default=1, show_default=True, type=click.IntRange(1, 256),
                 help="Threads per ccx process."),
    click.option("--ccx", "ccx_path", type=click.Path(dir_okay=False),
                 help="The ccx executable (default: GEARWEAR_CCX, then PATH)."),
    click.option("--keep-work", is_flag=True, help="Keep every ccx deck and result file."),
    click.option("--resume", is_flag=True,
                 help="Continue a killed run in --out from its last finished cycle."),
    click.option("--quiet", is_flag=True, help="Print only the final summary."),
    click.option("--verbose", is_flag=True, help="Also print a line per mesh position."),
    click.option("--allow-large", is_flag=True,
                 help="Run even past [mesh] max_elements (a machine that can take it)."),
    click.option("--ccx-timeout", type=_Finite(0.0, None),
                 help="Time limit of one ccx run in s (default: 20 times the slowest "
                      "position so far, at least 120 s; 0: none)."),
    click.option("--scheduler", metavar="ADDRESS",
                 help="A Dask scheduler (tcp://host:8786): each position of a pass runs as "
                      "a task on its workers (ccx and gearwear-ccx installed there at the "
                      "same paths, --out writable there); --jobs is then not used."),
)


def _loop_options(command):
    """The options every command that runs the wear loop takes."""
    for option in reversed(_LOOP_OPTIONS):
        command = option(command)
    return command


def _run_options(dn: int | None, loop: dict):
    from .run.wear_loop import RunOptions
    from .wear.increment import AdaptiveIncrement

    return RunOptions(cycle_increment=dn, jobs=loop["jobs"], threads=loop["threads"],
                      keep_work=loop["keep_work"], resume=loop["resume"],
                      adaptive=AdaptiveIncrement(tolerance=loop["tolerance"]),
                      allow_large=loop["allow_large"], ccx_timeout_s=loop["ccx_timeout"],
                      scheduler=loop["scheduler"])


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Run folder; one sub-folder per cycle increment.")
@click.option("--dN", "dn_values", multiple=True,
              help="Cycle increment (repeatable; a number, N, N/k, or auto: chosen per update "
                   "from an error estimate). Default: the case's [wear] cycle_increments, "
                   "else N and N/10 (the seed's Models 1 and 2).")
@_loop_options
def run(case_path: str, out_dir: str, dn_values: tuple[str, ...], **loop) -> None:
    """Wear of the pinion flank over the case's load cycles with CalculiX, against VDI 2736.

    On a terminal a live display shows the load cycles and the current pass with the time
    left; otherwise (batch jobs, CI) one line per cycle is printed.
    """
    with _reporter(loop["quiet"], loop["verbose"]) as progress:
        summaries, out, case = _run_models(case_path, out_dir, dn_values, loop["ccx_path"],
                                           lambda dn: _run_options(dn, loop), progress)
    for s in summaries:
        dn_text = (f"{s.cycle_increment:,}" if isinstance(s.cycle_increment, int)
                   else f"auto ({', '.join(f'{d:,}' for d in s.settings['cycle_increments'])})")
        click.echo(f"{case.name} dN = {dn_text}: {s.n_cycles} cycles, "
                   f"{s.ccx_runs} ccx runs, {s.runtime_s:.1f} s; relative L2 error vs VDI 2736 "
                   f"in the band {s.error_vs_vdi['relative_l2_band'] * 100:.1f} %")
    _write_report(out)
    click.echo(f"results in {out}")


def _write_report(folder: Path) -> None:
    """report.html of a finished folder; a report that cannot be written is a warning
    (the results it would show are all there)."""
    from .views.report import write_report

    try:
        path = write_report(folder)
    except (GearwearError, OSError) as err:
        click.echo(f"gearwear: warning: no report.html: {err}", err=True)
        return
    click.echo(f"report: {path}")


def _life_dn(text: str) -> int | None:
    """--dN of a life run: auto (default) or a whole number of cycles (1e5 is one; 1.5,
    inf and N/k are not)."""
    try:
        form, dn = cycle_increment_form(text, "--dN")
    except InputError:
        form, dn = "", 0
    if form == "auto":
        return None
    if form != "cycles" or dn < 1:
        raise InputError(f"--dN {shown(text)}: a life run takes a whole number of cycles or "
                         "auto")
    return dn


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Run folder: life.json, life.png and the wear run's files.")
@click.option("--wear-limit-mm", type=_Finite(), help="Allowable flank wear depth in mm.")
@click.option("--wear-limit-modules", type=_Finite(),
              help="Allowable flank wear in modules (default 0.1).")
@click.option("--dN", "dn_value", default="auto", show_default=True,
              help="Cycle increment: a whole number or auto (first update a tenth of VDI "
                   "2736's life at the maximum local wear).")
@click.option("--max-cycles", type=click.IntRange(1, None),
              help="Stop here if the limit is not reached (default: ten times VDI 2736's "
                   "longest life, a safety cap; the case's [load] cycles are no cap).")
@click.option("--converge", is_flag=True,
              help="Also run the life on two coarser meshes (element sizes x 1.3, x 1.69) "
                   "and with the step halved: each life's observed order, extrapolated "
                   "value and GCI (life.json's convergence block).")
@click.option("--until", type=click.Choice(["first", "wear"]), default="first",
              show_default=True,
              help="Stop at the first failure (wear limit, root fatigue, tooth "
                   "deflection), or run on to the wear limit.")
@click.option("--deformation-limit-modules", type=_Finite(),
              help="Tooth deflection limit along the line of action, in modules (default "
                   "VDI 2736's 0.07).")
@_loop_options
def life(case_path: str, out_dir: str, wear_limit_mm: float | None,
         wear_limit_modules: float | None, dn_value: str, max_cycles: int | None,
         converge: bool, until: str, deformation_limit_modules: float | None,
         **loop) -> None:
    """How long the pinion lasts: wear followed to a wear limit, FE against VDI 2736."""
    from .ccx.solver import find_ccx
    from .studies.convergence import convergence_lines
    from .studies.life import life_lines, plan_life, read_life, run_life, wear_limit

    with _reporter(loop["quiet"], loop["verbose"]) as progress:
        try:
            case, _ = _load(case_path)
            limit = wear_limit(case, wear_limit_mm, wear_limit_modules)
            plan = plan_life(case, _run_options(_life_dn(dn_value), loop), limit, max_cycles,
                             until, deformation_limit_modules)
            out = prepare_output_dir(out_dir)
            ccx = find_ccx(loop["ccx_path"], os.environ)
            if converge:
                block = _converged_life(case_path, out, plan, limit, max_cycles, ccx, loop)
                result = read_life(out / "life.json")
            else:
                result = run_life(plan, out, ccx, progress)
        except GearwearError as err:
            progress.run_finished()
            _fail(err)
    click.echo(f"wrote {out / 'life.json'}, {out / 'life.png'}")
    _write_report(out)
    if converge:
        for line in convergence_lines(block):
            click.echo(line)
    for line in life_lines(result):  # the last says what ended it: the limit or the cap
        click.echo(line)


def _converged_life(case_path: str, out: Path, plan, limit: float, max_cycles: int | None,
                    ccx, loop: dict) -> dict:
    """The life and its convergence study (each life prints a line as it ends)."""
    from .studies.convergence import converge_life

    say = (lambda line: None) if loop["quiet"] else click.echo
    return converge_life(Path(case_path), out, plan.opts, limit, max_cycles, str(ccx.path),
                         say)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False))
@click.option("--measured", "measured_paths", multiple=True, required=True,
              type=click.Path(dir_okay=False),
              help="CSV of the measured wear (repeatable): g_mm, radius_mm, roll_deg or "
                   "roll_rad with wear_mm (or wear_um); or mean_wear_mm; or mass_loss_mg "
                   "with density_g_per_cm3. Optional torque_Nm and cycles columns.")
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Fit folder: fit.json, fit.png, the fitted case and the trial runs.")
@click.option("--param", default="k_w", show_default=True,
              type=click.Choice(["k_w", "k_w,n"]),
              help="What to fit: the wear coefficient, or it and the pressure exponent n "
                   "(needs two load levels).")
@click.option("--cycles", type=click.IntRange(1, None),
              help="Load cycles of the measurement (default: its cycles column, else the "
                   "case's [load] cycles).")
@click.option("--dN", "dn_value", default="N/10", show_default=True,
              help="Cycle increment of the trial runs: a number, N, N/k or auto (a fixed "
                   "one keeps the misfit smooth in the parameters: auto may change its "
                   "updates between two trials).")
@_loop_options
def fit(case_path: str, measured_paths: tuple[str, ...], out_dir: str, param: str,
        cycles: int | None, dn_value: str, **loop) -> None:
    """Fit the wear coefficient (and n) so that the case's wear run matches a test."""
    from .ccx.solver import find_ccx
    from .inputs.case import read_toml
    from .inputs.measured import read_measured
    from .run.wear_loop import run_wear
    from .standards.vdi2736 import flank_length_mm
    from .studies.fit import Fitter, check_identifiable, reference_pressure, write_outputs
    from .studies.fit import fit as fit_law

    with _reporter(True, False) as progress:
        try:
            case, geo = _load(case_path)
            data = read_toml(Path(case_path), f"case file {case_path}", "")
            measurements = [m for path in measured_paths for m in read_measured(
                path, geo, case.torque_Nm, cycles or case.cycles, case.face_width_mm,
                flank_length_mm(geo))]
            check_identifiable(param, measurements)
            for m in measurements:  # a bad --dN is named before any run
                parse_cycle_increment(dn_value, m.cycles, "--dN")
            out = prepare_output_dir(out_dir)
            ccx = find_ccx(loop["ccx_path"], os.environ)

            def increment(trial: Case) -> int | None:
                return parse_cycle_increment(dn_value, trial.cycles, "--dN")

            def run(trial: Case, folder: Path) -> None:
                opts = replace(_run_options(increment(trial), loop), resume=True)
                run_wear(trial, opts, folder, ccx, progress)

            fitter = Fitter(data, case_path, case.pinion_material.name,
                            case.pinion_material.wear_coefficient_mm3_per_Nm,
                            param, reference_pressure(case, geo, param), measurements, run,
                            increment, out / "evaluations",
                            log=(lambda line: None) if loop["quiet"] else click.echo)
            result = fit_law(fitter)
            fitted = write_outputs(fitter, result, case, geo, out)
        except GearwearError as err:
            progress.run_finished()
            _fail(err)
    for line in result.lines():
        click.echo(line)
    click.echo(f"wrote {out / 'fit.json'}, {out / 'fit.png'}, {fitted} (for gearwear life)")


@contextlib.contextmanager
def _reporter(quiet: bool, verbose: bool):
    """Only warnings (stderr) with --quiet; a live display on a terminal; else one line
    per cycle."""
    from .common.progress import LineReporter, LiveReporter, QuietReporter

    if quiet:
        yield QuietReporter(lambda line: click.echo(line, err=True))
    elif sys.stdout.isatty():
        with LiveReporter(verbose) as live:
            yield live
    else:
        yield LineReporter(click.echo, verbose)


def _run_models(case_path: str, out_dir: str, dn_values: tuple[str, ...],
                ccx_path: str | None, options, progress):
    """One wear run per cycle increment into its own sub-folder, then the plots."""
    from .ccx.solver import find_ccx
    from .run.wear_loop import run_wear
    from .views.plots import plot_run

    try:
        case, _ = _load(case_path)
        # the inputs first: a bad --dN is named before the folder is made or ccx looked for
        increments = parse_dn(dn_values, case) if dn_values else case.cycle_increments()
        out = prepare_output_dir(out_dir)
        ccx = find_ccx(ccx_path, os.environ)
        summaries = []
        folders = [out / f"dN_{'auto' if dn is None else dn}" for dn in increments]
        for dn, folder in zip(increments, folders, strict=True):
            sub = prepare_output_dir(folder)
            summaries.append(run_wear(case, options(dn), sub, ccx, progress))
        plot_run(case, out, folders)
    except GearwearError as err:
        progress.run_finished()
        _fail(err)
    return summaries, out, case


@main.command()
@click.argument("folder", metavar="DIR", type=click.Path(file_okay=False))
def check(folder: str) -> None:
    """Report a run folder's state, running nothing.

    One line: finished, resumable from cycle k, or damaged (which files, why, and what
    to do). DIR may also be a folder of run folders (the dN_* ones `gearwear run`
    writes, a sweep's points): one line each.

    Exit status 0 when every run folder is intact (finished or resumable), 2 when one is
    damaged or DIR holds none.
    """
    from .run.folder_check import check_folders

    try:
        reports = check_folders(Path(folder))
    except GearwearError as err:
        _fail(err)
    for report in reports:
        click.echo(report.line)
    if not all(report.intact for report in reports):
        sys.exit(2)


@main.command()
@click.argument("sweep_path", metavar="SWEEP", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(),
              help="Sweep folder: a run folder per point, points.json, sweep.csv, plots.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run the points on the Dask cluster at this scheduler address "
                   "(ccx and gearwear-ccx installed on its workers; --out on a shared "
                   "file system). Default: a LocalCluster on this machine.")
@click.option("--workers", type=click.IntRange(1, 4096),
              help="LocalCluster worker processes (default: as many as points to run, "
                   "at most one per core).")
@click.option("--jobs", type=click.IntRange(1, 256),
              help="ccx processes per point (default: the cores the workers leave; with "
                   "--scheduler 1).")
@click.option("--ccx", "ccx_path", type=click.Path(dir_okay=False),
              help="The ccx executable (default: GEARWEAR_CCX, then PATH; on the workers "
                   "with --scheduler).")
@click.option("--resume", is_flag=True,
              help="Skip points finished in --out, resume the unfinished ones, run the rest.")
@click.option("--quiet", is_flag=True, help="Print only the final summary.")
def sweep(sweep_path: str, out_dir: str, scheduler: str | None, workers: int | None,
          jobs: int | None, ccx_path: str | None, resume: bool, quiet: bool) -> None:
    """A design study: the sweep file's points (a base case with keys varied), each a wear
    run, as Dask tasks; results in --out/sweep.csv and a plot per varied key."""
    from .studies.sweep import NOT_REACHED, load_sweep, run_sweep

    progress = None if quiet else (lambda line: click.echo(line))
    try:
        study = load_sweep(sweep_path)
        out = prepare_output_dir(out_dir)
        table = run_sweep(study, out, scheduler=scheduler, workers=workers, jobs=jobs,
                          resume=resume, ccx_path=ccx_path, progress=progress)
    except GearwearError as err:
        _fail(err)
    short = int((table["status"] == NOT_REACHED).sum())  # ran well, stopped by their cap
    failed = int((~table["status"].isin(["done", NOT_REACHED])).sum())
    _write_report(out)
    click.echo(f"{len(table) - failed - short} of {len(table)} points done, "
               + (f"{short} {NOT_REACHED} (see sweep.csv's message), " if short else "")
               + f"{failed} failed; results in {out / 'sweep.csv'}")
    if failed:
        sys.exit(1)


@main.command()
@click.argument("folder", metavar="DIR", type=click.Path(file_okay=False))
def report(folder: str) -> None:
    """Write DIR/report.html for a finished run, life or sweep folder: one page with the
    case, VDI 2736, the history, every figure, the settings and versions (no network)."""
    from .views.report import write_report

    try:
        path = write_report(Path(folder))
    except GearwearError as err:
        _fail(err)
    click.echo(f"wrote {path}")


if __name__ == "__main__":  # pragma: no cover
    main()
