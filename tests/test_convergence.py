"""A life with its numerical error (issue 35): the grid convergence index against a
hand-worked example, the kinds of a triple, the step's share, and a coarse `gearwear life
--converge` from its command line."""

import json
import math
from pathlib import Path

import pytest
from _cases import coarse_frictionless_seed
from click.testing import CliRunner

from gearwear_ccx.cli import main
from gearwear_ccx.common.errors import GearwearError
from gearwear_ccx.run.wear_loop import RunOptions
from gearwear_ccx.studies.convergence import (
    REFINEMENT_RATIO,
    convergence_block,
    convergence_lines,
    criterion_convergence,
    grid_convergence,
    halved_step,
    observed_order,
    scaled_mesh,
    study_runs,
)
from gearwear_ccx.wear.increment import AdaptiveIncrement


def test_gci_of_celik_et_al_table_1():
    """Celik et al. 2008 (J. Fluids Eng. 130 078001), Table 1, phi = the dimensionless
    reattachment length on 18,000 / 8,000 / 4,500 cells, unequal ratios r21 = 1.5 and
    r32 = 1.333: p = 1.53, phi_ext = 6.1685, e_a = 1.5 %, e_ext = 1.7 %, GCI = 2.2 %."""
    h = tuple(1.0 / math.sqrt(n) for n in (18_000, 8_000, 4_500))
    g = grid_convergence(h, (6.063, 5.972, 5.863))
    assert g.kind == "monotone" and g.asymptotic and g.safety_factor == 1.25
    assert g.order == pytest.approx(1.53, abs=0.005)
    assert g.extrapolated == pytest.approx(6.1685, abs=5e-4)
    assert g.relative_change == pytest.approx(0.015, abs=5e-4)
    assert g.extrapolated_error == pytest.approx(0.017, abs=5e-4)
    assert g.gci == pytest.approx(0.022, abs=5e-4)


def test_equal_ratios_give_the_exact_order_and_richardson():
    """phi(h) = 10 + 3 h^2 on h = 1, 1.3, 1.69: p = 2 and phi_ext = 10 to rounding."""
    h = (1.0, 1.3, 1.69)
    g = grid_convergence(h, tuple(10.0 + 3.0 * x ** 2 for x in h))
    assert g.order == pytest.approx(2.0, rel=1e-9)
    assert g.extrapolated == pytest.approx(10.0, rel=1e-12)
    # and the same from the order by hand: e21 = 3 (1.69 - 1), e32 = 3 (2.8561 - 1.69)
    assert observed_order(1.3, 1.3, 3 * 0.69, 3 * (2.8561 - 1.69)) == pytest.approx(2.0)


@pytest.mark.parametrize(("values", "kind"), [
    ((100.0, 110.0, 105.0), "oscillatory"),  # R = e21/e32 = 10 / -5 < 0
    ((100.0, 110.0, 115.0), "divergent"),    # R = 2: the change grows as the mesh refines
    ((100.0, 100.0, 120.0), "unchanged"),
])
def test_a_triple_that_is_not_monotone_has_no_extrapolation(values, kind):
    g = grid_convergence((1.0, 1.3, 1.69), values)
    assert g.kind == kind
    if kind == "unchanged":
        assert (g.extrapolated, g.gci) == (100.0, 0.0)
    else:
        assert g.extrapolated is None and g.gci is None and g.order is None
        assert not g.asymptotic


def test_outside_the_asymptotic_range_the_safety_factor_is_3():
    """phi = 10 + h^6: an observed order of 6, past 0.5-3: F_s = 3."""
    h = (1.0, 1.3, 1.69)
    g = grid_convergence(h, tuple(10.0 + x ** 6 for x in h))
    assert g.order == pytest.approx(6.0) and not g.asymptotic and g.safety_factor == 3.0
    assert g.gci == pytest.approx(3.0 * g.relative_change / (1.3 ** 6 - 1.0))


def test_a_life_not_reached_on_one_mesh_is_said_so():
    g = grid_convergence((1.0, 1.3, 1.69), (100.0, None, 90.0))
    assert g.kind == "not reached" and g.gci is None


def test_the_step_share():
    c = criterion_convergence("max", "life_cycles_fe_max", (1.0, 1.3, 1.69),
                              (100.0, 101.0, 102.5), 100.5)
    assert c.step_error == pytest.approx(0.005)
    assert c.step_share == pytest.approx(0.005 / (0.005 + c.grid.gci))


def test_the_study_scales_the_element_sizes_and_halves_the_step(tmp_path):
    data = {"mesh": {"contact_size_mm": 0.045, "fine_depth_mm": 0.3}, "name": "x"}
    assert scaled_mesh(data, 1.3, 0.045, 1.0)["mesh"] == {
        "contact_size_mm": pytest.approx(0.0585), "global_size_mm": 1.3,
        "fine_depth_mm": 0.3}
    assert data["mesh"] == {"contact_size_mm": 0.045, "fine_depth_mm": 0.3}  # a copy
    auto = RunOptions(None, adaptive=AdaptiveIncrement(tolerance=0.02))
    assert halved_step(auto).adaptive.tolerance == 0.01
    assert halved_step(RunOptions(200_000)).cycle_increment == 100_000
    runs = study_runs(data, "case", tmp_path, auto, 0.045, 1.0)
    assert [r.name for r in runs] == ["step / 2", "case mesh", "mesh x 1.3", "mesh x 1.69"]
    assert [r.contact_size_mm for r in runs] == pytest.approx(
        [0.045, 0.045, 0.045 * REFINEMENT_RATIO, 0.045 * REFINEMENT_RATIO ** 2])
    assert runs[1].folder == str(tmp_path)
    assert Path(runs[3].folder).parent == tmp_path / "convergence"
    # the smoothing as the case sets it: nothing added to the coarser meshes
    assert all("wear" not in r.case for r in runs)


@pytest.mark.ccx
def test_a_coarse_life_with_its_error_bar(tmp_path):
    """`gearwear life --converge` on the coarse frictionless seed to 0.02 mm with dN =
    200,000: four lives (the case's in --out, three under convergence/), life.json's
    convergence block with each criterion's three lives (the case mesh's equal to the
    life's own), the halved step's, a kind; where monotone the extrapolated life lies
    within the GCI band of the case mesh's, on the far side from the coarser mesh's; the
    printed table, convergence.png and report.html's table."""
    out, case = tmp_path / "life", coarse_frictionless_seed(tmp_path)
    res = CliRunner().invoke(main, ["life", str(case), "--out", str(out),
                                    "--wear-limit-mm", "0.02", "--dN", "200000",
                                    "--converge", "--quiet"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "life.json").read_text())
    block = data["convergence"]
    assert [r["name"] for r in block["runs"]] == ["step / 2", "case mesh", "mesh x 1.3",
                                                  "mesh x 1.69"]
    assert [r["dN"] for r in block["runs"]] == [100_000, 200_000, 200_000, 200_000]
    crit = {c["criterion"]: c for c in block["criteria"]}
    assert set(crit) == {"maximum", "flank mean"}
    for c in crit.values():
        g = c["grid"]
        assert g["values"][0] == data[c["key"]]
        assert all(v is not None and v > 0 for v in g["values"])
        assert g["kind"] in ("monotone", "oscillatory", "divergent", "unchanged")
        if g["kind"] == "monotone":
            f1, f2 = g["values"][:2]
            assert abs(g["extrapolated"] - f1) <= g["gci"] * f1
            assert (g["extrapolated"] - f1) * (f1 - f2) > 0
        else:
            assert g["extrapolated"] is None
        assert c["halved_step_life"] > 0 and c["step_error"] is not None
    for name in ("step_half", "mesh_x1.3", "mesh_x1.69"):
        assert (out / "convergence" / name / "life.json").is_file()
    assert (out / "convergence.png").stat().st_size > 10_000
    assert "mesh convergence (contact sizes 0.08, 0.104, 0.1352 mm; r = 1.3)" in res.output
    assert "life +- GCI: maximum" in res.output
    page = (out / "report.html").read_text()
    assert "Numerical error of the lives" in page and "convergence/step_half" not in page
    assert convergence_lines(block)[2].split()[:4] == [
        "maximum", *(f"{v:,.0f}" for v in crit["maximum"]["grid"]["values"])]


def test_a_failed_life_of_the_study_is_an_error(tmp_path):
    runs = study_runs({}, "case", tmp_path, RunOptions(None), 0.05, 1.0)
    results = {r.name: {"name": r.name, "ok": True, "life": {}} for r in runs}
    results["mesh x 1.69"] = {"name": "mesh x 1.69", "ok": False, "message": "ccx died"}
    with pytest.raises(GearwearError, match="mesh x 1.69: ccx died"):
        convergence_block(runs, results)


def test_the_spread_is_the_error_bar_of_lives_that_are_not_monotone():
    """The seed's default life by the largest wear, measured with --converge (2026-12-22):
    5,233,802 / 5,177,181 / 5,184,751 load cycles on 0.045 / 0.0585 / 0.07605 mm,
    oscillatory: no GCI, a spread of 1.08 % of the case mesh's."""
    g = grid_convergence((0.045, 0.0585, 0.07605), (5_233_802, 5_177_181, 5_184_751))
    assert g.kind == "oscillatory" and g.gci is None
    assert g.spread == pytest.approx((5_233_802 - 5_177_181) / 5_233_802)
    assert grid_convergence((1.0, 1.3, 1.69), (100.0, 101.0, 102.5)).spread == \
        pytest.approx(0.025)


def test_a_monotone_triple_outside_the_asymptotic_range_takes_the_larger_factor():
    """POM/PA66's flank-mean life, measured with --converge (2026-12-22): 4,624,670 /
    4,624,438 / 4,601,439 load cycles on 0.018 / 0.0234 / 0.03042 mm, monotone with an
    observed order of 17.5, far outside 0.5-3: F_s = 3, not asymptotic, Richardson's
    value 4,624,672 and a GCI that rounds to 0.00 %."""
    g = grid_convergence((0.018, 0.0234, 0.03042), (4_624_670, 4_624_438, 4_601_439))
    assert g.kind == "monotone" and not g.asymptotic
    assert g.order == pytest.approx(17.52, abs=0.01)
    assert g.safety_factor == 3.0
    assert g.extrapolated == pytest.approx(4_624_672, abs=1.0)
    assert 0.0 < g.gci < 5e-5
