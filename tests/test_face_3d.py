"""The 3D check of the face's sections (ccx/face_deck.py, engines/face_3d.py) on the
coarse frictionless seed, 7 layers: with every z held the 3D body is the sections' plane
strain, and must give their rotation and an even load; free and misaligned it carries
the torque, and away from the face ends it follows the sections' load."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from _paths import CASES

from gearwear_ccx.ccx.solver import find_ccx
from gearwear_ccx.common.errors import InputError
from gearwear_ccx.common.progress import Reporter
from gearwear_ccx.engines.condensed import CondensedEngine
from gearwear_ccx.engines.face import face_pass, face_points
from gearwear_ccx.engines.face_3d import solve_3d_position
from gearwear_ccx.engines.face_coupling import coupling_for
from gearwear_ccx.engines.fields import Flanks, closing_angle
from gearwear_ccx.engines.seam import PassSettings
from gearwear_ccx.inputs.case import FaceSpec, load_case
from gearwear_ccx.model.positions import pass_positions
from gearwear_ccx.wear.scene import build_scene

pytestmark = pytest.mark.ccx

LAYERS = 7


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    case = load_case(CASES / "seed_pom_steel_frictionless.toml")
    case = replace(case, mesh=replace(case.mesh, contact_size_mm=0.1, global_size_mm=1.5))
    scene, pair, _ = build_scene(case)
    model = pair.model(scene)
    ccx = find_ccx(None, os.environ)
    bodies = CondensedEngine(ccx, Reporter()).bodies(
        scene, model, tmp_path_factory.mktemp("stiffness"), PassSettings(), "the test mesh")
    positions = pass_positions(case, scene.geo, 0.0)
    return scene, model, bodies, ccx, positions[len(positions) // 2]


def _with_face(scene, face: FaceSpec):
    return replace(scene, case=replace(scene.case, face=face))


def test_held_z_is_the_sections_plane_strain(coarse, tmp_path):
    """Aligned, every node's z held: each plane carries the sections' load to 1e-3 (the
    moment about the pinion centre over r_b1 and the plane's width), the planes' moments
    sum to the torque to 1e-3, and the rotation is the sections' to 1e-3 of its elastic
    part (ccx's 3D surface-to-surface contact against the condensed plane solve)."""
    scene, model, bodies, ccx, pos = coarse
    section = face_pass(scene, model, bodies, [pos])[0]
    closing = closing_angle(scene, Flanks.of(model), pos.roll_rad)
    res = solve_3d_position(scene, model, pos, LAYERS, section.angle_rad, tmp_path, ccx,
                            hold_z=True)
    assert len(res.z_mm) == LAYERS + 1
    assert np.allclose(res.load_N_per_mm, section.load_N_per_mm[0], rtol=1e-3)
    assert res.moment_Nmm == pytest.approx(res.torque_Nmm, rel=1e-3)
    assert abs(res.angle_rad - section.angle_rad) < 1e-3 * (section.angle_rad - closing)


@pytest.fixture(scope="module")
def misaligned(coarse, tmp_path_factory):
    """The coarse seed misaligned by 20 um: its sections and its 3D body, free."""
    scene, model, bodies, ccx, pos = coarse
    scene = _with_face(scene, FaceSpec(misalignment_mm=0.02))
    section = face_pass(scene, model, bodies, [pos])[0]
    closing = closing_angle(scene, Flanks.of(model), pos.roll_rad)
    res = solve_3d_position(scene, model, pos, LAYERS, section.angle_rad,
                            tmp_path_factory.mktemp("face3d"), ccx)
    return scene, section, closing, res


def test_a_misaligned_3d_face_follows_the_sections_inside(misaligned):
    """Misaligned by 20 um, the 3D body free: the moment balances the torque to 1e-3; the
    load per unit length falls across the face as the sections' and, at the planes at
    least 3 mm from the face ends, within 5 % of it (measured 0.4-1.0 %); the free ends
    make the 3D body softer: its rotation 2-6 % of the elastic angle above the sections'
    (measured 3.5 %)."""
    scene, section, closing, res = misaligned
    points = face_points(scene.case)
    expected = np.interp(res.z_mm, points.z_mm, section.load_N_per_mm)
    assert res.moment_Nmm == pytest.approx(res.torque_Nmm, rel=1e-3)
    assert np.all(np.diff(res.load_N_per_mm) < 0.0)
    inside = np.abs(res.z_mm) <= 0.5 * scene.case.face_width_mm - 3.0 + 1e-9
    assert np.all(np.abs(res.load_N_per_mm[inside] / expected[inside] - 1.0) < 0.05)
    extra = (res.angle_rad - section.angle_rad) / (section.angle_rad - closing)
    assert 0.02 < extra < 0.06


def test_the_coupled_sections_turn_as_the_3d_face(coarse, misaligned, tmp_path):
    """The same sections coupled by the pinion's 3D stiffness (engines/face_coupling.py,
    its own ccx export): the torque still balances to 1e-9, the rotation comes within 1 %
    of the 3D body's elastic angle (uncoupled: 3.5 % short), the load at the planes at
    least 3 mm from the ends within 3 % of the 3D body's, and the end planes' within 10 %
    (uncoupled: 10-20 % above it)."""
    _, model, bodies, ccx, pos = coarse
    scene, _, closing, res = misaligned
    positions = pass_positions(scene.case, scene.geo, 0.0)
    coupling = coupling_for(scene.case, (positions[0].g_mm, positions[-1].g_mm), tmp_path,
                            ccx)
    coupled = face_pass(scene, model, bodies, [pos], coupling=coupling)[0]
    points = face_points(scene.case)
    rb = scene.geo.pinion.base_radius_mm
    assert float(points.weight_mm @ coupled.load_N_per_mm) * rb == pytest.approx(
        coupled.torque_Nmm, rel=1e-9)
    off = (coupled.angle_rad - res.angle_rad) / (res.angle_rad - closing)
    load = np.interp(res.z_mm, points.z_mm, coupled.load_N_per_mm)
    diff = res.load_N_per_mm / load - 1.0
    inside = np.abs(res.z_mm) <= 0.5 * scene.case.face_width_mm - 3.0 + 1e-9
    print(f"rotation {100 * off:+.2f} % of the 3D elastic angle, inside "
          f"{100 * np.max(np.abs(diff[inside])):.2f} %, ends {100 * diff[0]:+.2f} / "
          f"{100 * diff[-1]:+.2f} %")
    assert abs(off) < 0.01
    assert np.max(np.abs(diff[inside])) < 0.03
    assert abs(diff[0]) < 0.10 and abs(diff[-1]) < 0.10


def test_an_elastic_gear_is_refused(coarse, tmp_path):
    """The reactions of a held gear are the contact forces: an elastic gear is refused
    with the key to change."""
    scene, model, _, ccx, pos = coarse
    with pytest.raises(InputError, match="rigid_master"):
        solve_3d_position(replace(scene, rigid_master=False), model, pos, LAYERS, 0.0,
                          tmp_path, ccx)
