"""The face's sections coupled by the teeth's 3D stiffness (engines/face_coupling.py):
the Newton solve against the linear system it must reduce to, and the coupling that
ccx's 3D stiffness gives the coarse seed (symmetric, mirror-symmetric across the face,
the free ends softer than the middle, and the same when the element layers are halved).
The coupled sections against the 3D contact body: tests/test_face_3d.py."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from _paths import CASES

from gearwear_ccx.ccx.solver import find_ccx
from gearwear_ccx.engines.face import FacePoints, TorqueCurve, face_torques
from gearwear_ccx.engines.face_coupling import coupling_for, coupling_hats
from gearwear_ccx.inputs.case import load_case
from gearwear_ccx.model.positions import pass_positions
from gearwear_ccx.wear.scene import build_scene


def _linear_curve(stiffness: float, closing: float) -> TorqueCurve:
    angles = closing + np.array([0.0, 1e-3, 2e-3, 4e-3, 8e-3])
    return TorqueCurve(angles, stiffness * (angles - closing), np.zeros(5))


def test_coupled_linear_springs_solve_the_linear_system():
    """Linear sections (torque k (theta - gap / r - a0) per mm) with a smooth coupling
    kernel (a Gaussian, plus the ends' softening): Newton's torques are the linear
    system's to 1e-9, and they balance the torque to 1e-12."""
    n, b, r, k, a0 = 21, 14.0, 40.0, 5.0e5, 0.01
    z = np.linspace(-0.5 * b, 0.5 * b, n)
    w = np.full(n, b / (n - 1))
    w[[0, -1]] *= 0.5
    gap = 0.02 * (z / b + 0.5)
    points = FacePoints(z, w, gap)
    kernel = -2e-4 * np.exp(-((z[:, None] - z[None, :]) / 2.0) ** 2) + np.diag(
        1e-4 * (np.abs(z) > 6.0))
    matrix = kernel * w[None, :]  # mm per N/mm at each point
    total = 16000.0
    curve = _linear_curve(k, a0)
    theta, torque = face_torques(curve, points, total, r, lambda _: matrix)
    system = np.zeros((n + 1, n + 1))
    system[:n, :n] = np.eye(n) + k * matrix / r ** 2
    system[:n, n] = -k
    system[n, :n] = w
    rhs = np.append(-k * (gap / r + a0), total)
    expected = np.linalg.solve(system, rhs)
    assert np.all(expected[:n] > 0.0)  # the whole face touches
    assert np.allclose(torque, expected[:n], rtol=1e-9)
    assert theta == pytest.approx(expected[n], rel=1e-9)
    assert float(w @ torque) == pytest.approx(total, rel=1e-12)
    plain_theta, plain = face_torques(curve, points, total, r)
    assert np.max(np.abs(plain / torque - 1.0)) > 0.01  # the kernel changes the loads


@pytest.mark.ccx
def test_the_coarse_seeds_coupling_from_its_3d_stiffness(tmp_path):
    """The coarse seed's pinion: the extra compliance D is symmetric before it is made so
    (reciprocity, 1e-6 of its largest entry), mirror-symmetric across the face middle
    (1e-6), its even load (1 N/mm at mid-profile) takes more approach at the end hats
    than in the middle (the free ends), and one element layer per hat gives the
    approach of two within 3 % over the face's mean and at the hats 3 mm or more from
    the ends (nearer the ends it is a free edge's, and moves 4-18 %)."""
    case = load_case(CASES / "seed_pom_steel_frictionless.toml")
    case = replace(case, mesh=replace(case.mesh, contact_size_mm=0.1, global_size_mm=1.5))
    scene, _, _ = build_scene(case)
    positions = pass_positions(case, scene.geo, 0.0)
    span = (positions[0].g_mm, positions[-1].g_mm)
    ccx = find_ccx(None, os.environ)
    approach = {}
    for layers in (1, 2):
        body = coupling_for(case, span, tmp_path / str(layers), ccx,
                            layers_per_hat=layers).bodies[0]
        hats, m = len(body.z_mm), len(body.radius_mm)
        assert hats == coupling_hats(case) + 1
        d = body.extra_mm_per_N
        assert np.allclose(d, d.T, atol=1e-6 * np.abs(d).max())
        mirror = (np.arange(hats)[::-1][:, None] * m + np.arange(m)[None, :]).ravel()
        assert np.allclose(d, d[np.ix_(mirror, mirror)], atol=1e-6 * np.abs(d).max())
        width = np.full(hats, body.z_mm[1] - body.z_mm[0])
        width[[0, -1]] *= 0.5
        loads = np.zeros(hats * m)
        loads[np.arange(hats) * m + m // 2] = width
        approach[layers] = (d @ loads)[np.arange(hats) * m + m // 2]
        assert approach[layers][0] > approach[layers][hats // 2] > 0.0
    print("approach per N/mm (um):", np.round(1e3 * approach[1], 4), np.round(
        1e3 * approach[2], 4))
    inside = np.abs(body.z_mm) <= 0.5 * case.face_width_mm - 3.0 + 1e-9
    assert np.allclose(approach[1][inside], approach[2][inside], rtol=0.03)
    assert width @ approach[1] == pytest.approx(width @ approach[2], rel=0.03)


def test_the_teeth_of_a_contact_follow_the_curves_shares():
    """A curve of a three-tooth model: a contact's teeth take the curve's shares at the
    contact's torque (linear between its solves), each at g + offset p_bt, and a tooth
    pair is the contact's pair plus the tooth's offset (NaN: never loaded, share 0)."""
    from gearwear_ccx.engines.face_coupling import SectionTerms, contact_teeth

    angles = np.array([0.0, 1e-3, 2e-3, 3e-3])
    share = np.array([[0.0, 1.0, 0.0], [0.2, 0.8, 0.0], [0.4, 0.6, 0.0]])
    curve = TorqueCurve(angles, np.array([0.0, 10.0, 20.0, 30.0]), np.zeros(4), share,
                        np.array([-1.0, 0.0, np.nan]))
    terms = SectionTerms(np.array([0, 1, 0, 1]), np.zeros(4, dtype=int),
                         np.array([1.0, 0.3, 0.0, 0.7]), np.zeros(4), np.ones(4))
    got_share, tooth, g = contact_teeth([curve], terms, np.array([15.0, 25.0]),
                                        np.array([14.0, 15.0]), np.array([0, -1]), 8.0)
    assert np.allclose(got_share, [[0.1, 0.9, 0.0], [0.3, 0.7, 0.0]])
    assert np.array_equal(tooth, [[-1, 0, 0], [-2, -1, -1]])
    assert np.allclose(g, [[6.0, 14.0, 14.0], [7.0, 15.0, 15.0]])
    assert np.allclose(got_share.sum(axis=1), 1.0)


def test_the_coupling_meshes_its_own_linear_tooth():
    """The coupling's 3D body is stacked from linear elements of one tooth a gear at
    0.08 normal module on the flank, whatever the case's order, tooth count and (finer)
    contact size: a quadratic three-tooth case still takes the default coupling."""
    from gearwear_ccx.engines.face_coupling import coupling_case

    case = load_case(CASES / "seed_pom_steel.toml")
    case = replace(case, mesh=replace(case.mesh, order=2, pinion_teeth=3, gear_teeth=3))
    mesh = coupling_case(case).mesh
    assert (mesh.order, mesh.pinion_teeth, mesh.gear_teeth) == (1, 1, 1)
    assert mesh.contact_size_mm == pytest.approx(0.08 * 2.5)
    coarse = replace(case, mesh=replace(case.mesh, contact_size_mm=0.5))
    assert coupling_case(coarse).mesh.contact_size_mm == 0.5
