"""The load across the face width (engines/face.py, `gearwear face`): the sections'
torque balance, ISO 6336-1's face load factor (exact for linear springs, both branches),
the misaligned coarse seed against ISO's formula with the model's own stiffness, and the
wear run's refusal of what it does not model."""

import json
import math
import os
import subprocess
import sys
import tomllib
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from _paths import CASES

from gearwear_ccx.ccx.solver import find_ccx
from gearwear_ccx.common.progress import Reporter
from gearwear_ccx.engines.condensed import CondensedEngine
from gearwear_ccx.engines.face import (
    FacePoints,
    TorqueCurve,
    face_pass,
    face_points,
    secant_stiffness,
    share_rotation,
)
from gearwear_ccx.engines.fields import Flanks, closing_angle
from gearwear_ccx.engines.seam import PassSettings
from gearwear_ccx.inputs.case import FaceSpec, load_case, parse_case
from gearwear_ccx.model.positions import pass_positions, torque_per_width
from gearwear_ccx.standards.iso6336 import face_load_factor
from gearwear_ccx.wear.scene import build_scene


def test_iso_face_load_factor_by_hand():
    """K_Hbeta = 1 + F_betay c / (2 F_m/b) up to 2, sqrt(2 F_betay c / (F_m/b)) above:
    20 um, 0.3 N/(mm um), 25.4 N/mm -> 1.1181; 100 um, 1, 10 N/mm -> sqrt(20); both
    branches meet at 2."""
    assert face_load_factor(20.0, 0.3, 25.4) == pytest.approx(1.0 + 6.0 / 50.8, rel=1e-12)
    assert face_load_factor(100.0, 1.0, 10.0) == pytest.approx(math.sqrt(20.0), rel=1e-12)
    assert face_load_factor(20.0, 1.0, 10.0) == pytest.approx(2.0, rel=1e-12)
    assert face_load_factor(20.0, 1.0001, 10.0) == pytest.approx(2.0, rel=1e-4)


def _linear_face(misalignment_mm: float, n: int):
    """A transverse model that is a linear spring, k N mm per mm per rad from angle 0,
    and a face of 14 mm misaligned linearly."""
    rb, k, b = 42.0, 4.0e6, 14.0
    curve = TorqueCurve(np.array([0.0, 1e-3, 2e-3, 4e-3]), k * np.array([0.0, 1e-3, 2e-3,
                                                                       4e-3]), np.zeros(4))
    z = np.linspace(-0.5 * b, 0.5 * b, n)
    w = np.full(n, b / (n - 1))
    w[[0, -1]] *= 0.5
    points = FacePoints(z, w, misalignment_mm * (z / b + 0.5))
    return rb, k, b, curve, points


@pytest.mark.parametrize("misalignment_um", [10.0, 40.0, 400.0])
def test_sections_on_linear_springs_give_iso_exactly(misalignment_um):
    """Sections that are linear springs (c = k / r_b^2) under a linear gap: the torques
    sum to the total to 1e-12, and K_Hbeta is ISO 6336-1's formula: to 1e-9 while the
    whole face carries (a linear load), to 1e-4 on part of it (a triangle: 1001 points,
    the trapezoidal rule across the kink)."""
    n = 1001
    rb, k, b, curve, points = _linear_face(1e-3 * misalignment_um, n)
    total = 2000.0 * b  # N mm
    theta = share_rotation(curve, points, total, rb)
    torque = curve.torque_at(theta - points.gap_mm / rb)
    assert float(points.weight_mm @ torque) == pytest.approx(total, rel=1e-12)
    load = torque / rb
    mean = total / b / rb
    kh = load.max() / mean
    c = k / rb**2 / 1e3  # N/(mm um)
    iso = face_load_factor(misalignment_um, c, mean)
    if iso <= 2.0:
        assert kh == pytest.approx(iso, rel=1e-9)
        assert np.allclose(np.diff(load, 2), 0.0, atol=1e-9 * mean)
    else:
        assert kh == pytest.approx(iso, rel=1e-4)
        assert np.sum(load == 0.0) > 0.1 * n  # part of the face carries nothing


def _coarse(face: FaceSpec, points: int = 41):
    case = load_case(CASES / "seed_pom_steel_frictionless.toml")
    return replace(case, face=face, mesh=replace(case.mesh, contact_size_mm=0.1,
                                                 global_size_mm=1.5, face_points=points))


@pytest.fixture(scope="module")
def coarse_bodies(tmp_path_factory):
    case = _coarse(FaceSpec())
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    bodies = CondensedEngine(find_ccx(None, os.environ), Reporter()).bodies(
        scene, model, tmp_path_factory.mktemp("face"), PassSettings(), "the test mesh")
    return scene, model, bodies


def _positions(scene, every: int = 6):
    return pass_positions(scene.case, scene.geo, 0.0)[::every]


@pytest.mark.ccx
def test_an_even_face_is_the_transverse_model(coarse_bodies):
    """No misalignment, no crowning: every point carries the mean load (K_Hbeta = 1 to
    1e-12), at the transverse model's own rotation under the mean torque."""
    scene, model, bodies = coarse_bodies
    results = face_pass(scene, model, bodies, _positions(scene))
    points = face_points(scene.case)
    for r in results:
        assert abs(r.face_load_factor(points) - 1.0) < 1e-12
        mean_angle = r.curve.angle_rad[list(r.curve.torque_Nmm_per_mm).index(
            torque_per_width(scene.case, scene.geo, r.g_mm))]
        assert r.angle_rad == pytest.approx(mean_angle, rel=1e-9)


@pytest.mark.ccx
def test_a_misaligned_face_balances_and_follows_iso(coarse_bodies):
    """20 um of misalignment on the coarse frictionless seed: at every position the
    points' torques sum to the position's torque to 1e-9, the load is linear across the
    face (second differences below 1 % of the mean: the contact's stiffness grows a
    little with its load), K_Hbeta lies within 6 % above ISO 6336-1's formula with the
    model's own secant stiffness (the stiffening), and a direct transverse solve at the
    most loaded point's torque turns to the rotation the face gives it minus its gap,
    within 1 % of its elastic angle (the interpolation of the torque curve)."""
    from gearwear_ccx.engines.face import _solve_at

    scene, model, bodies = coarse_bodies
    case = replace(scene.case, face=FaceSpec(misalignment_mm=0.02))
    scene = replace(scene, case=case)
    points = face_points(case)
    positions = _positions(scene)
    results = face_pass(scene, model, bodies, positions)
    rb = scene.geo.pinion.base_radius_mm
    ratios = []
    for r in results:
        torque = r.load_N_per_mm * rb
        assert float(points.weight_mm @ torque) == pytest.approx(r.torque_Nmm, rel=1e-9)
        mean = r.torque_Nmm / case.face_width_mm / rb
        assert np.max(np.abs(np.diff(r.load_N_per_mm, 2))) < 0.01 * mean
        iso = face_load_factor(20.0, secant_stiffness(r, case, rb), mean)
        ratios.append(r.face_load_factor(points) / iso)
    print("K_Hbeta over ISO's formula with the model's stiffness:",
          np.round(ratios, 4))
    assert 1.0 <= min(ratios) and max(ratios) < 1.06
    pos, r = positions[2], results[2]
    top = int(np.argmax(r.load_N_per_mm))
    flanks = Flanks.of(model)
    closing = closing_angle(scene, flanks, pos.roll_rad)
    angle = _solve_at(scene, bodies, pos, closing, r.load_N_per_mm[top] * rb,
                      r.angle_rad - closing, "check").angle_rad
    expected = r.angle_rad - points.gap_mm[top] / rb
    assert abs(angle - expected) < 0.01 * (expected - closing)


def _case_file(tmp_path, misalignment_um: float):
    """The coarse frictionless seed misaligned, as a case file."""
    text = (CASES / "seed_pom_steel_frictionless.toml").read_text()
    text = text.replace("face_width_mm = 14.0",
                        f"face_width_mm = 14.0\nmisalignment_um = {misalignment_um}")
    text = text.replace("contact_size_mm = 0.045", "contact_size_mm = 0.1")
    text = text.replace("global_size_mm = 1.0 ", "global_size_mm = 1.5 ")
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def _gearwear(*args):
    return subprocess.run([sys.executable, "-m", "gearwear_ccx.cli", *map(str, args)],
                          capture_output=True, text=True)


@pytest.mark.ccx
def test_gearwear_face_writes_its_table_and_the_wear_run_refuses(tmp_path):
    """`gearwear face` on the coarse misaligned seed: face.csv holds every position at
    41 points, face.json's K_Hbeta is the table's largest load over its mean, ISO 6336-1's
    is printed; `gearwear run` of the same case exits 2 naming the key and the command
    that takes it."""
    case = _case_file(tmp_path, 20.0)
    res = _gearwear("face", case, "--out", tmp_path / "face", "--quiet")
    assert res.returncode == 0, res.stderr
    assert "ISO 6336-1 K_Hbeta: 1." in res.stdout
    table = pd.read_csv(tmp_path / "face" / "face.csv")
    summary = json.loads((tmp_path / "face" / "face.json").read_text())
    assert len(table) == 41 * len(summary["g_mm"])
    k = table.groupby("g_mm")["load_N_per_mm"].agg(
        lambda s: s.max() / np.trapezoid(s, dx=1.0) * (len(s) - 1))
    assert np.allclose(k.to_numpy(), summary["face_load_factor"], rtol=1e-6)
    assert (tmp_path / "face" / "face.png").is_file()
    assert (tmp_path / "face" / "face_maps.png").stat().st_size > 10_000
    import meshio

    flank = meshio.read(tmp_path / "face" / "face_flank.vtu")
    assert len(flank.points) == 41 * len(summary["g_mm"])
    assert np.ptp(flank.points[:, 2]) == pytest.approx(14.0)  # the face width
    pressure = flank.point_data["p_max_unworn_MPa"]
    assert pressure.max() == pytest.approx(table["p_max_MPa"].max(), rel=1e-7)
    run = _gearwear("run", case, "--out", tmp_path / "run")
    assert run.returncode == 2
    assert "misalignment_um" in run.stderr and "gearwear face" in run.stderr


def test_face_keys_in_micrometres():
    data = tomllib.loads((CASES / "seed_pom_steel.toml").read_text())
    data["pair"]["misalignment_um"] = 15
    data["pinion"]["lead_crowning_um"] = 8
    data["gear"]["lead_crowning_um"] = 4
    case = parse_case(data)
    assert case.face == FaceSpec(0.015, 0.008, 0.004)
    assert not case.face.even and load_case(CASES / "seed_pom_steel.toml").face.even
    z = face_points(replace(case, mesh=replace(case.mesh, face_points=5)))
    assert np.allclose(z.gap_mm, 0.015 * np.array([0, 0.25, 0.5, 0.75, 1.0])
                       + 0.012 * np.array([1.0, 0.25, 0.0, 0.25, 1.0]))


def _synthetic_life(folder, wear_steps_mm, g_mm=15.0):
    """A life folder of uniform wear along the path: update k's wear is the sum of the
    first k steps at every g (pinion rows only: a rigid gear)."""
    (folder / "cycles").mkdir(parents=True)
    total, rows = 0.0, []
    for k, step in enumerate(wear_steps_mm, start=1):
        total += step
        pd.DataFrame({"body": "pinion", "g_mm": [g_mm - 5.0, g_mm + 5.0],
                      "wear_mm": [total, total]}).to_csv(
            folder / "cycles" / f"wear_{k:03d}.csv", index=False)
        rows.append({"cycle": k, "cycles_done": 100_000 * k})
    pd.DataFrame(rows).to_csv(folder / "history.csv", index=False)


def test_the_run_in_of_linear_springs_decays_as_the_exponential(tmp_path):
    """Sections that are linear springs (c per mm of approach) with a linear gap: the
    wear takes w_j / w_m of the mean's, so the gap's uneven part decays as
    exp(-c W / w_m) with the mean wear W, and K_Hbeta - 1 with it (to 1e-6: each sub-step
    is integrated as that exponential); the mean load's wear is the life's (1e-12);
    an even face keeps every section at the mean wear exactly."""
    from gearwear_ccx.engines.face import FacePosition
    from gearwear_ccx.studies.face_life import face_run_in

    rb, k, b, curve, points = _linear_face(0.02, 41)
    total = 2000.0 * b
    position = FacePosition(15.0, 0.0, total, np.zeros(41), np.zeros(41), curve)
    steps = [0.005] * 12  # mm of mean wear per update
    _synthetic_life(tmp_path / "life", steps)
    run_in = face_run_in([position], points, tmp_path / "life", rb)
    c_per_mm, mean_load = k / rb**2, total / b / rb
    worn_before = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
    expected = 1.0 + (run_in.face_load_factor[0] - 1.0) * np.exp(
        -c_per_mm * worn_before / mean_load)
    print("K_Hbeta", np.round(run_in.face_load_factor, 4), "exact", np.round(expected, 4))
    assert np.allclose(run_in.face_load_factor - 1.0, expected - 1.0, rtol=1e-6)
    assert np.all(np.diff(run_in.face_load_factor) < 0.0)
    assert np.allclose(run_in.max_wear_mean_load_mm, np.cumsum(steps), rtol=1e-12)
    assert np.all(run_in.max_wear_face_mm > run_in.max_wear_mean_load_mm)
    even = replace(points, gap_mm=np.zeros(41))
    flat = face_run_in([position], even, tmp_path / "life", rb)
    assert np.array_equal(flat.max_wear_face_mm, flat.max_wear_mean_load_mm)
    assert np.all(np.abs(flat.face_load_factor - 1.0) < 1e-12)


@pytest.mark.ccx
def test_gearwear_face_run_in_over_the_even_life(tmp_path):
    """`gearwear face --run-in` on the coarse seed misaligned by 20 um: the even face's
    life runs into DIR/life, and over it the wear evens the load (the pass's mean
    K_Hbeta falls), the face's most worn section wears more than the mean load and
    reaches the limit sooner; face_life.csv has a row per update of the life."""
    case = _case_file(tmp_path, 20.0)
    res = _gearwear("face", case, "--out", tmp_path / "face", "--run-in", "--quiet")
    assert res.returncode == 0, res.stderr
    block = json.loads((tmp_path / "face" / "face.json").read_text())["run_in"]
    history = pd.read_csv(tmp_path / "face" / "life" / "history.csv")
    table = pd.read_csv(tmp_path / "face" / "face_life.csv")
    assert len(table) == len(history)
    print({k: v for k, v in block.items() if k != "wear_map_end_mm"})
    worn = np.asarray(block["wear_map_end_mm"])  # (positions, points): the loaded end
    assert worn.shape == (len(json.loads((tmp_path / "face" / "face.json").read_text())[
        "g_mm"]), 41)
    assert worn[:, 0].max() > worn[:, -1].max() > 0.0  # no gap at z = -b/2: the loaded end
    assert block["face_load_factor_mean_last"] < block["face_load_factor_mean_first"]
    assert block["wear_ratio_max_end"] > 1.0 and block["wear_ratio_mean_end"] > 1.0
    assert block["life_cycles_max_face"] < block["life_cycles_max_mean_load"]
    assert (tmp_path / "face" / "face_life.png").is_file()
    assert "run-in over the even face's life" in res.stdout
    last = pd.read_csv(tmp_path / "face" / "face_life" / f"face_{len(history):03d}.csv")
    assert np.allclose(last["wear_mm"].to_numpy(), worn.ravel(), rtol=1e-8)
    first = pd.read_csv(tmp_path / "face" / "face_life" / "face_001.csv")
    assert first.groupby("g_mm")["load_over_mean"].max().max() == pytest.approx(
        block["face_load_factor_first"], rel=1e-8)
