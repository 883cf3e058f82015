"""benchmarks/ runs with today's code: every script there, at its smallest setting
(``--smoke --out DIR``: the coarsest / fewest-points version, every output into DIR), exits
0 and writes its table or figure with real numbers in it, and leaves the committed
results in benchmarks/ and docs/ alone. benchmarks/RESULTS.md lists the scripts and the
closed rounds whose scripts were removed.

Every smoke run starts ccx. The slow ones (about a minute or more on a busy 2-core
machine) are full_size as well, out of CI's default selection; all of them:
``pytest -m "benchmark_smoke or not benchmark_smoke" tests/test_benchmarks.py``."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from _paths import REPO

pytestmark = [pytest.mark.benchmark_smoke, pytest.mark.ccx]

BENCH = REPO / "benchmarks"
SMOKE_TIMEOUT_S = 900


def _json(path: Path):
    return json.loads(path.read_text())


def _finite(*values) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


def _table_rows(md: Path) -> list[list[str]]:
    """The body rows of a Markdown file's tables, as lists of stripped cells."""
    rows = []
    for line in md.read_text().splitlines():
        if line.startswith("|") and not re.match(r"^\|[-| ]+\|$", line):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def check_bdm_ccx_vs_scipy(out: Path) -> None:
    rows = [r for r in _table_rows(out / "bdm_ccx_vs_scipy.md") if r[0] == "1"]
    assert len(rows) == 1
    nodes, rel_frd, rel_dat = int(rows[0][2]), float(rows[0][7]), float(rows[0][9])
    assert nodes > 100
    assert 0 < rel_frd < 1e-4 and 0 < rel_dat < 1e-5  # ccx and scipy agree to print rounding


def check_condensed_defaults(out: Path) -> None:
    rows = _json(out / "condensed_defaults.json")
    assert list(rows) == ["model1"]
    r = rows["model1"]
    assert r["ccx_runs"] == 1 and r["positions"] > 10
    assert 0.05 < r["err_relative_l2_band"] < 0.5  # one update against the 1e6-cycle reference
    assert "| model1 |" in (out / "condensed_defaults.md").read_text()


def check_condensed_vs_positions(out: Path) -> None:
    (row,) = _json(out / "condensed_vs_positions.json")
    assert (row["case"], row["state"]) == ("seed_pom_steel", "unworn")
    assert row["positions"] >= 4
    assert 0 <= row["pinion_band_l2"] < 0.05
    assert abs(row["mean_angle_condensed_mrad"] / row["mean_angle_positions_mrad"] - 1) < 0.01
    assert len(_table_rows(out / "condensed_vs_positions.md")) == 2  # header and the row


def check_hard_cases(out: Path) -> None:
    (row,) = _json(out / "hard_cases.json")
    assert (row["case"], row["outcome"]) == ("large-dN", "finished")
    assert 0 < row["error_vs_vdi"] < 0.3 and 0 < row["min_scaled_jacobian"] <= 1


def check_life(out: Path) -> None:
    records = _json(out / "life.json")
    assert list(records) == ["smoke-coarse-life"]
    r = records["smoke-coarse-life"]
    assert r["exit"] == 0 and r["updates"] >= 2
    life = r["life"]
    assert life["reached"] and _finite(life["life_cycles_fe_max"], life["life_cycles_vdi_max"])
    assert 0.5 < life["life_cycles_fe_max"] / life["life_cycles_vdi_max"] < 2.0
    lives = [row for row in _table_rows(out / "life.md") if row[0].startswith("smoke-")]
    assert len(lives) == 4  # three lives and the run's row


def check_load_limit(out: Path) -> None:
    (row,) = _json(out / "load_limit.json")
    assert row["torque_Nm"] == 16.0 and row["ok"]
    assert 0.8 < row["p_max"] / row["p0_MPa"] < 1.25  # ccx's peak near Hertz at this load
    assert "| 16 |" in (out / "load_limit.md").read_text()


def check_rotating_vs_positions(out: Path) -> None:
    result = _json(out / "rotating_vs_positions.json")
    assert list(result["model1"]) == ["rotating mu=0.25", "positions mu=0.25"]
    for r in result["model1"].values():
        assert r["ccx_runs"] >= 1 and 0 < r["error_vs_vdi"] < 0.5
        assert 0.7 < r["pitch"]["p_max_over_hertz"] < 1.3
    (pair,) = result["model1_errors"]["pairs"].values()
    assert 0 < pair["wear_mm"] < 0.3
    assert "rotating mu=0.25 vs positions mu=0.25" in (
        out / "rotating_vs_positions.md").read_text()


def check_run_scaling(out: Path) -> None:
    rows = _json(out / "run_scaling.json")
    assert list(rows) == ["jobs 2", "1 Dask workers"]
    wear = [r["max_wear_mm"] for r in rows.values()]
    assert wear[0] > 0 and abs(wear[1] / wear[0] - 1) < 1e-3
    assert len(_table_rows(out / "run_scaling.md")) == 3


def check_seed_models(out: Path) -> None:
    result = _json(out / "seed_models.json")
    assert [r["dN"] for r in result["runs"]] == [1_000_000, 500_000, 250_000]
    assert all(0 < r["error_vs_vdi"] < 0.5 and r["max_wear_mm"] > 0 for r in result["runs"])
    assert _finite(*result["dN_N2_vs_N4"].values())


def check_seed_reference(out: Path) -> None:
    import pandas as pd

    meta = _json(out / "seed_reference.json")
    assert meta["cycle_increment"] == 500_000 and meta["ccx_runs"] >= 2
    prof = pd.read_csv(out / "seed_reference.csv")
    assert len(prof) > 20 and prof["in_band"].sum() > 5
    assert 0.01 < prof["wear_mm"].max() < 1.0


def check_size_estimate(out: Path) -> None:
    data = _json(out / "size_estimate.json")
    assert len(data["meshes"]) == 4 and len(data["ccx"]) == 2
    for r in data["meshes"]:
        assert 0.8 < r["pinion_elements_estimate"] / r["pinion_elements"] < 1.25
    assert all(r["cpu_s"] > 0 and r["iterations"] > 0 for r in data["ccx"])
    assert "## ccx per contact position" in (out / "size_estimate.md").read_text()


def check_sweep_vs_loop(out: Path) -> None:
    info = _json(out / "sweep_vs_loop.json")
    assert info["points"] == 2 and len(info["rows"]) == 3
    for row in info["rows"]:
        assert row["ccx_runs"] >= 2 and row["max_wear_vs_loop"] < 0.01
        assert _finite(row["rounds"][0]["wall_s"])


def check_wear_law(out: Path) -> None:
    results = _json(out / "wear_law.json")
    for law in ("constant", "n1"):
        life = results[law]["life"]
        assert life["reached"] and life["life_cycles_fe_max"] > 0
        assert 0 < results[law]["dN_100000"]["error_vs_vdi"] < 1
    assert 0.5 < results["n1_over_constant"]["dN_1000000"]["max_wear_mm"] < 2
    assert (out / "seed_wear_law.png").stat().st_size > 10_000


def check_face_3d(out: Path) -> None:
    (rec,) = _json(out / "face_3d.json").values()
    (row,) = rec["positions"]
    assert rec["layers"] == 5 and row["elements"] > 1000
    assert abs(row["moment_over_torque"] - 1.0) < 1e-3  # the planes carry the torque
    assert 0.0 < row["largest_difference_inside"] < 0.05
    assert 0.0 < row["rotation_difference_of_elastic"] < 0.1  # the free ends: softer
    assert (out / "face_3d_check.png").stat().st_size > 10_000


def check_face_coupling(out: Path) -> None:
    (rec,) = _json(out / "face_coupling.json").values()
    (row,) = rec["positions"]
    plain, coupled = row["uncoupled"], row["coupled"]
    # the coupled sections turn as the 3D body, the uncoupled ones short of it
    assert abs(coupled["rotation_difference_of_elastic"]) < 0.01
    assert plain["rotation_difference_of_elastic"] > 0.02
    assert coupled["largest_difference_inside"] < 0.05
    assert (out / "face_coupling.md").read_text().count("| misaligned |") == 2


def check_gap_correction(out: Path) -> None:
    data = _json(out / "gap_correction.json")
    rows = data["positions"]
    assert data["cycles"] > 0 and len(rows) >= 5
    # the wear opened a gap at every position, and the worn tooth answers with its own
    # stiffness, not the unworn one's: the check can tell them apart
    assert all(r["gap_um"] > 0.0 for r in rows)
    low, high = data["tangent_stiffness_range"]
    assert 0.5 < low < 1.0 < high < 1.5
    assert (out / "life" / "history.csv").is_file()


def check_fine_mesh_cost(out: Path) -> None:
    data = _json(out / "fine_mesh_cost.json")
    (cond,) = data["condensation"]
    assert cond["dofs"] > 1000 and cond["condensed"] == 2 * cond["flank_nodes"]
    assert cond["compliance_max_rel_diff"] < 1e-10  # the Schur variant is the same matrix
    assert cond["condense_schur_s"] > 0 and cond["condense_original_s"] > 0


def check_root_stress(out: Path) -> None:
    data = _json(out / "root_stress.json")
    (conv,) = data["convergence"]
    assert 20.0 < conv["tension_MPa"] < 50.0 and conv["compression_MPa"] < 0.0
    (iso,) = data["iso"]
    assert 0.6 < iso["fe_over_iso"] < 1.2 and iso["iso"] == "tip, Y_Fa Y_Sa"
    (life,) = data["lives"]
    assert life["first_failure"] == "wear (maximum)" and life["root_damage"] > 0.0
    assert "FE root fatigue" in (out / "root_stress.md").read_text()


SLOW = pytest.mark.full_size  # a minute or more on a busy 2-core machine
SCRIPTS = [
    pytest.param("bdm_ccx_vs_scipy", check_bdm_ccx_vs_scipy, id="bdm_ccx_vs_scipy"),
    pytest.param("condensed_defaults", check_condensed_defaults, id="condensed_defaults"),
    pytest.param("condensed_vs_positions", check_condensed_vs_positions,
                 id="condensed_vs_positions"),
    pytest.param("face_3d", check_face_3d, id="face_3d"),
    pytest.param("face_coupling", check_face_coupling, id="face_coupling"),
    pytest.param("gap_correction", check_gap_correction, id="gap_correction"),
    pytest.param("fine_mesh_cost", check_fine_mesh_cost, marks=SLOW, id="fine_mesh_cost"),
    pytest.param("hard_cases", check_hard_cases, id="hard_cases"),
    pytest.param("life", check_life, id="life"),
    pytest.param("load_limit", check_load_limit, id="load_limit"),
    pytest.param("rotating_vs_positions", check_rotating_vs_positions, marks=SLOW,
                 id="rotating_vs_positions"),
    pytest.param("root_stress", check_root_stress, marks=SLOW, id="root_stress"),
    pytest.param("run_scaling", check_run_scaling, id="run_scaling"),
    pytest.param("seed_models", check_seed_models, id="seed_models"),
    pytest.param("seed_reference", check_seed_reference, id="seed_reference"),
    pytest.param("size_estimate", check_size_estimate, id="size_estimate"),
    pytest.param("sweep_vs_loop", check_sweep_vs_loop, marks=SLOW, id="sweep_vs_loop"),
    pytest.param("wear_law", check_wear_law, marks=SLOW, id="wear_law"),
]


def _committed_results() -> dict[Path, int]:
    """The results a smoke run must not write: benchmarks/' tables and data, docs/ figures."""
    files = [p for p in BENCH.rglob("*") if p.is_file() and p.suffix != ".py"
             and "__pycache__" not in p.parts]
    files += list((REPO / "docs").glob("*.png"))
    return {p: p.stat().st_mtime_ns for p in files}


@pytest.mark.parametrize("script, check", SCRIPTS)
def test_benchmark_runs_at_its_smallest_setting(script, check, tmp_path):
    before = _committed_results()
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(BENCH / f"{script}.py"), "--smoke", "--out",
                           str(out)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=SMOKE_TIMEOUT_S)
    assert proc.returncode == 0, f"{script} --smoke:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    check(out)
    changed = sorted(str(p.relative_to(REPO)) for p, t in before.items()
                     if p.exists() and p.stat().st_mtime_ns != t)
    assert not changed, f"{script} --smoke wrote over committed results: {changed}"


def test_every_script_has_a_smoke_test_and_a_row_in_results():
    """A script added to benchmarks/ needs its --smoke case here and its row in the
    Scripts table of benchmarks/RESULTS.md (and a removed one loses both)."""
    scripts = sorted(p.stem for p in BENCH.glob("*.py"))
    assert sorted(p.values[0] for p in SCRIPTS) == scripts
    text = (BENCH / "RESULTS.md").read_text()
    scripts_table = text.split("## Scripts", 1)[1].split("\n## ", 1)[0]
    listed = sorted(set(re.findall(r"^\| `?(\w+)\.py`? \|", scripts_table, re.M)))
    assert listed == scripts
