"""Helical pairs (gear/geometry.transverse_section, engines/helical.py, `gearwear face`):
the transverse section against the textbook formulas, the contact lines against ISO
6336's mean length, the torque balance over the sections, and the commands that still
take spur pairs only."""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from _paths import CASES
from click.testing import CliRunner

from gearwear_ccx.ccx.solver import find_ccx
from gearwear_ccx.cli import main
from gearwear_ccx.common.errors import InputError
from gearwear_ccx.common.progress import Reporter
from gearwear_ccx.engines.condensed import CondensedEngine
from gearwear_ccx.engines.face import FacePoints, TorqueCurve, face_points
from gearwear_ccx.engines.helical import (
    CurveGrid,
    HelicalSetting,
    contact_line_length_mm,
    contacts_at,
    helical_pass,
    solve_helical_position,
)
from gearwear_ccx.engines.seam import PassSettings
from gearwear_ccx.gear.geometry import pair_geometry
from gearwear_ccx.inputs.case import FaceSpec, load_case, parse_case
from gearwear_ccx.model.positions import friction_load_factor, pass_positions
from gearwear_ccx.wear.scene import build_scene

SEED = CASES / "seed_pom_steel.toml"


def _helical(beta_deg: float, face_width_mm: float | None = None, **mesh):
    case = load_case(SEED)
    pair = replace(case.pair, helix_angle_deg=beta_deg)
    case = replace(case, pair=pair, mesh=replace(case.mesh, **mesh))
    if face_width_mm is not None:
        case = replace(case, face_width_mm=face_width_mm)
    return case, pair_geometry(pair)


def test_transverse_section_by_hand():
    """The seed made helical at 15 degrees: m_t = m_n / cos(beta) = 2.58819 mm, tan
    alpha_t = tan(20 deg) / cos(beta) (20.6469 deg), tan beta_b = tan(beta) cos(alpha_t)
    (14.0761 deg), the zero-shift centre distance m_t (z1 + z2) / 2 = 93.1749 mm, the
    root circle r - 1.25 m_n, eps_beta = b sin(beta) / (pi m_n) = 0.46138; -15 degrees
    only turns the base helix's sign; 0 is the spur pair itself."""
    case, geo = _helical(15.0)
    beta = math.radians(15.0)
    m_t = 2.5 / math.cos(beta)
    alpha_t = math.atan(math.tan(math.radians(20.0)) / math.cos(beta))
    assert geo.pinion.module_mm == pytest.approx(m_t, rel=1e-12)
    assert geo.pinion.pressure_angle_rad == pytest.approx(alpha_t, rel=1e-12)
    assert geo.base_helix_angle_rad == pytest.approx(
        math.atan(math.tan(beta) * math.cos(alpha_t)), rel=1e-12)
    assert math.degrees(geo.base_helix_angle_rad) == pytest.approx(14.0761, abs=1e-4)
    assert geo.center_distance_mm == pytest.approx(m_t * 36, rel=1e-12)
    assert geo.pinion.root_radius_mm == pytest.approx(m_t * 18 - 1.25 * 2.5, rel=1e-12)
    assert geo.pinion.tip_radius_mm == pytest.approx(m_t * 18 + 2.5, rel=1e-12)
    assert geo.pinion.base_pitch_mm == pytest.approx(math.pi * m_t * math.cos(alpha_t))
    assert geo.overlap_ratio(14.0) == pytest.approx(14.0 * math.sin(beta) / (math.pi * 2.5))
    _, left = _helical(-15.0)
    assert left.base_helix_angle_rad == pytest.approx(-geo.base_helix_angle_rad, rel=1e-12)
    assert pair_geometry(replace(case.pair, helix_angle_deg=0.0)) == pair_geometry(
        load_case(SEED).pair)


def test_tooth_loss_degree_with_the_helix():
    """Ohlendorf's H_V for the seed made helical at 15 degrees: pi (u + 1) / (z1 u
    cos(beta_b)) (1 - eps_alpha + eps_1^2 + eps_2^2) with the transverse ratios (eps_1 =
    eps_2 = eps_alpha / 2 for the symmetric pair; 0.12372 with eps_alpha 1.6125), the
    spur pair's value unchanged."""
    from gearwear_ccx.gear.geometry import tooth_loss_degree

    _, geo = _helical(15.0)
    eps = geo.contact_ratio
    by_hand = (math.pi * 2.0 / (36.0 * math.cos(geo.base_helix_angle_rad))
               * (1.0 - eps + 2.0 * (0.5 * eps) ** 2))
    assert tooth_loss_degree(geo) == pytest.approx(by_hand, rel=1e-9)
    assert tooth_loss_degree(geo) == pytest.approx(0.12372, abs=5e-5)
    spur = pair_geometry(load_case(SEED).pair)
    e = spur.contact_ratio
    assert tooth_loss_degree(spur) == pytest.approx(math.pi * 2.0 / 36.0 * (
        1.0 - e + 2.0 * (0.5 * e) ** 2), rel=1e-12)


@pytest.mark.parametrize("beta_deg", [8.0, 15.0, 30.0])
def test_contact_lines_average_iso(beta_deg):
    """The contact lines of the one-tooth-pair model (every pair whose path A..E covers a
    section's g) over a base pitch of positions: their mean length is ISO 6336's
    b eps_alpha / cos(beta_b) to 0.2 % (1001 sections); with eps_beta = 1 (the face
    width pi m_n / sin beta) it is that length at every position, to 0.3 %."""
    for width in (14.0, math.pi * 2.5 / math.sin(math.radians(beta_deg))):
        case, geo = _helical(beta_deg, width, face_points=1001)
        points = face_points(case)
        loa, pb = geo.line_of_action, geo.pinion.base_pitch_mm
        iso = width * geo.contact_ratio / math.cos(geo.base_helix_angle_rad)
        lengths = []
        for g0 in loa.g_C_mm + pb * (np.arange(200) / 200.0 - 0.5):
            c = contacts_at(float(g0), points, geo, (loa.g_A_mm, loa.g_E_mm), True)
            lengths.append(points.weight_mm[c.point].sum() / math.cos(geo.base_helix_angle_rad))
        assert np.mean(lengths) == pytest.approx(iso, rel=2e-3)
        if width != 14.0:
            assert np.allclose(lengths, iso, rtol=3e-3)


def _spring_grid(geo, k: float, n: int = 9) -> CurveGrid:
    """Curves of a linear spring (k N mm per mm per rad from a closing angle of 1e-3
    rad) at n positions over A..E."""
    loa = geo.line_of_action
    g = np.linspace(loa.g_A_mm, loa.g_E_mm, n)
    angles = 1e-3 + np.array([0.0, 1e-3, 2e-3, 8e-3])
    curves = [TorqueCurve(angles, k * (angles - 1e-3), np.zeros(4)) for _ in g]
    return CurveGrid(g, curves)


@pytest.mark.parametrize("misalignment_um", [0.0, 20.0])
def test_helical_sections_on_linear_springs(misalignment_um):
    """Identical linear springs at every position (the seed made helical at 15 degrees,
    friction 0.2): the contacts' pinion torques (each section's over its friction
    factor) sum to the torque to 1e-8 (the rotation is found to 1e-10 of its span);
    aligned, every contact carries the same load per unit length, the torque over r_b1
    and over the sum of the sections' friction-weighted widths; misaligned, the load
    falls linearly with the gap along each pair where it touches (slope -k / r_b1^2),
    and 20 um leaves part of the face unloaded."""
    case, geo = _helical(15.0, face_points=201)
    mu = 0.2
    case = replace(case, wear=replace(case.wear, friction_coefficient=mu),
                   face=FaceSpec(misalignment_mm=1e-3 * misalignment_um))
    points = face_points(case)
    grid = _spring_grid(geo, 4.0e6)
    loa = geo.line_of_action
    setting = HelicalSetting(points, (loa.g_A_mm, loa.g_E_mm), True)
    scene = SimpleNamespace(case=case, geo=geo)
    rb = geo.pinion.base_radius_mm
    for g0 in np.linspace(loa.g_A_mm, loa.g_E_mm, 7):
        r = solve_helical_position(scene, None, grid, float(g0), setting, 1e-3, "test")
        friction = np.array([friction_load_factor(geo, float(g), mu) for g in r.contact_g_mm])
        weight = points.weight_mm[r.point_index]
        assert float(np.sum(weight * r.load_N_per_mm * rb / friction)) == pytest.approx(
            case.torque_Nmm, rel=1e-8)
        if misalignment_um == 0.0:
            expected = case.torque_Nmm / rb / float(np.sum(weight / friction))
            assert np.allclose(r.load_N_per_mm, expected, rtol=1e-9)
            continue
        for pair in np.unique(r.pair):
            on = (r.pair == pair) & (r.load_N_per_mm > 0.0)
            load, gap = r.load_N_per_mm[on], points.gap_mm[r.point_index[on]]
            slope = np.polyfit(gap, load, 1)[0]
            assert slope == pytest.approx(-4.0e6 / rb**2, rel=1e-6)


def _coarse_helical(beta_deg: float, torque_scale: float = 1.0):
    case = load_case(CASES / "seed_pom_steel_frictionless.toml")
    case = replace(case, pair=replace(case.pair, helix_angle_deg=beta_deg),
                   torque_Nm=torque_scale * case.torque_Nm,
                   mesh=replace(case.mesh, contact_size_mm=0.1, global_size_mm=1.5))
    return case


@pytest.mark.ccx
def test_helical_seed_balances_and_its_light_load_lines_are_iso(tmp_path):
    """The coarse frictionless seed made helical at 15 degrees: at every position the
    contacts carry the torque to 1e-8; at a twentieth of the torque the contact lines
    carrying load average ISO 6336's b eps_alpha / cos(beta_b) over a base pitch to 1 %
    (the deflection lengthens them a little past A and E), and at every position
    they are the geometric lines but for the last section at each end."""
    case = _coarse_helical(15.0, 0.05)
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    bodies = CondensedEngine(find_ccx(None, os.environ), Reporter()).bodies(
        scene, model, tmp_path / "work", PassSettings(), "the test mesh")
    positions = pass_positions(case, scene.geo, 0.0)
    results = helical_pass(scene, model, bodies, positions)
    points = face_points(case)
    geo = scene.geo
    rb = geo.pinion.base_radius_mm
    for r in results:
        assert float(points.weight_mm[r.point_index] @ r.load_N_per_mm) * rb == \
            pytest.approx(case.torque_Nmm, rel=1e-8)
        loaded = contact_line_length_mm(r, points, geo, True)
        every = contact_line_length_mm(r, points, geo, False)
        assert every - loaded <= 2.0 * points.weight_mm.max() / math.cos(
            geo.base_helix_angle_rad) + 1e-9
    g = np.array([r.g_mm for r in results])
    lengths = np.array([contact_line_length_mm(r, points, geo, True) for r in results])
    pb, centre = geo.pinion.base_pitch_mm, geo.line_of_action.g_C_mm
    window = np.linspace(centre - 0.5 * pb, centre + 0.5 * pb, 401)
    iso = case.face_width_mm * geo.contact_ratio / math.cos(geo.base_helix_angle_rad)
    assert float(np.mean(np.interp(window, g, lengths))) == pytest.approx(iso, rel=0.01)


@pytest.mark.ccx
def test_gearwear_face_on_a_helical_case(tmp_path):
    """`gearwear face` on the coarse seed made helical (20 degrees, left hand) and
    misaligned by 20 um: face.json's helix block holds the helix and eps_beta, face.csv a
    row per contact with its pair, the mean contact line over a base pitch is within 1 %
    of ISO's, and the misalignment's own factor (over the aligned face on the same
    curves) lies between 1 and the peak-over-mean factor."""
    case_path = tmp_path / "helical.toml"
    text = SEED.read_text().replace("helix_angle_deg = 0.0",
                                    "helix_angle_deg = -20.0\nmisalignment_um = 20.0")
    text = text.replace("contact_size_mm = 0.045", "contact_size_mm = 0.1")
    case_path.write_text(text)
    res = CliRunner().invoke(main, ["face", str(case_path), "--out", str(tmp_path / "out"),
                                    "--quiet"])
    assert res.exit_code == 0, res.output
    block = json.loads((tmp_path / "out" / "face.json").read_text())["helix"]
    assert block["helix_angle_deg"] == pytest.approx(-20.0)
    assert block["overlap_ratio"] == pytest.approx(
        14.0 * math.sin(math.radians(20.0)) / (math.pi * 2.5), rel=1e-12)
    assert block["mean_contact_line_length_mm"] == pytest.approx(
        block["iso_mean_contact_line_length_mm"], rel=0.01)
    summary = json.loads((tmp_path / "out" / "face.json").read_text())
    assert 1.0 < block["largest_deviation_factor"] < summary["largest"]
    assert block["vdi_life_cycles"] == pytest.approx(
        0.25 / block["vdi_mean_wear_mm_per_cycle"], rel=1e-12)
    assert "VDI 2736-2" in res.output
    import pandas as pd

    table = pd.read_csv(tmp_path / "out" / "face.csv")
    assert set(table["pair"]) >= {-1, 0, 1}
    assert "eps_beta" in res.output


def _seed_with(tmp_path, old: str, new: str):
    path = tmp_path / "case.toml"
    path.write_text(SEED.read_text().replace(old, new))
    return path


@pytest.mark.parametrize("command", [["run"], ["life"], ["vdi"]])
def test_spur_commands_refuse_a_helix(tmp_path, command):
    """The wear runs and VDI 2736 take spur pairs only: exit 2 with the key and the
    command that takes the helix."""
    path = _seed_with(tmp_path, "helix_angle_deg = 0.0", "helix_angle_deg = 12.0")
    args = [*command, str(path)] + ([] if command == ["vdi"] else ["--out",
                                                                   str(tmp_path / "o")])
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    assert "pair.helix_angle_deg" in res.output and "gearwear face" in res.output


def test_operation_with_a_helix_is_refused():
    """VDI 2736-2's temperatures are spur formulas: [operation] with a helix is refused
    at reading, naming both."""
    data = tomllib.loads(SEED.read_text())
    data["operation"] = {"speed_rpm": 1000.0, "ambient_C": 23.0}
    data["pair"]["helix_angle_deg"] = 10.0
    with pytest.raises(InputError, match=r"operation.*helix_angle_deg"):
        parse_case(data)


def test_the_helical_run_in_needs_one_tooth_pair():
    """A helical pair's run-in follows each point of the flank: with neighbouring teeth
    in the model (whose curves share a section's load between teeth) it is refused,
    naming the keys; with one tooth pair it is taken."""
    from gearwear_ccx.studies.face_life import check_run_in

    case, _ = _helical(10.0, pinion_teeth=3, gear_teeth=3)
    with pytest.raises(InputError, match="pinion_teeth"):
        check_run_in(case)
    check_run_in(_helical(10.0)[0])


@pytest.mark.ccx
def test_gearwear_face_runs_in_a_helical_pair(tmp_path):
    """`gearwear face --run-in` on the coarse seed made helical (15 degrees), aligned:
    the transverse section's life runs into DIR/life (a spur pair of m_t = m_n /
    cos(beta)), the wear limit is 0.1 normal module, the run-in starts from the pass's
    own factors (the largest load along the contact lines over their mean), and over it
    the contact lines' uneven load wears into the flank and evens itself (the pass's
    mean factor falls); face_life.csv has a row per update, the wear map a row per
    position and a column per point."""
    import pandas as pd

    case_path = tmp_path / "helical.toml"
    text = SEED.read_text().replace("helix_angle_deg = 0.0", "helix_angle_deg = 15.0")
    text = text.replace("contact_size_mm = 0.045", "contact_size_mm = 0.1")
    text = text.replace("global_size_mm = 1.0 ", "global_size_mm = 1.5 ")
    case_path.write_text(text)
    res = CliRunner().invoke(main, ["face", str(case_path), "--out", str(tmp_path / "out"),
                                    "--run-in", "--quiet"])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "out" / "face.json").read_text())
    block = summary["run_in"]
    print({k: v for k, v in block.items() if k != "wear_map_end_mm"})
    assert block["wear_limit_mm"] == pytest.approx(0.25, rel=1e-12)
    assert f"m_t = {2.5 / math.cos(math.radians(15.0)):.5g} mm" in block["reference_life"]
    first, last = block["face_load_factor_mean_first"], block["face_load_factor_mean_last"]
    assert first == pytest.approx(np.mean(summary["face_load_factor"]), rel=1e-9)
    assert first > 1.1 and last < first
    assert block["life_cycles_max_face"] > 0.0
    history = pd.read_csv(tmp_path / "out" / "life" / "history.csv")
    assert len(pd.read_csv(tmp_path / "out" / "face_life.csv")) == len(history)
    assert np.asarray(block["wear_map_end_mm"]).shape == (len(summary["g_mm"]), 41)


def test_sections_share_their_widths():
    """FacePoints' trapezoidal weights sum to the face width (the contact lines' length
    rests on them)."""
    case, _ = _helical(15.0, face_points=41)
    points = face_points(case)
    assert isinstance(points, FacePoints)
    assert float(points.weight_mm.sum()) == pytest.approx(case.face_width_mm, rel=1e-12)
