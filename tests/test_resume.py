"""Resumable runs: a run killed mid-cycle continues with --resume to the same result."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from _cases import with_wear
from _paths import CASES

pytestmark = pytest.mark.ccx


def _case(tmp_path, cycles=300_000, name="resume-test"):
    text = (CASES / "seed_pom_steel.toml").read_text()
    text = text.replace('name = "seed-pom-steel"', f'name = "{name}"')
    text = text.replace("cycles = 1_000_000", f"cycles = {cycles}")
    text = text.replace("contact_size_mm = 0.045", "contact_size_mm = 0.08")  # coarse: fast
    text = with_wear(text, "cycle_increments = [100_000]\nband_step_fraction = 1.5")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _run(case, out, *extra, **kw):
    cmd = [sys.executable, "-m", "gearwear_ccx.cli", "run", str(case), "--out", str(out),
           "--quiet", *extra]
    # run outside the checkout: the installed package is the one under test
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=case.parent,
                          **kw)


def test_killed_run_resumes_to_the_same_result(tmp_path):
    """Killed inside cycle 2 of 3: the position engine, whose pass takes tens of seconds,
    so that the kill lands inside a cycle (the condensed engine's takes about one)."""
    case = _case(tmp_path)
    case.write_text(with_wear(case.read_text(), 'engine = "positions"'))
    full = _run(case, tmp_path / "full")
    assert full.returncode == 0, full.stderr
    # start again and kill it (SIGTERM to the whole process group) during cycle 2
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "gearwear_ccx.cli", "run", str(case), "--out", str(out),
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, cwd=tmp_path)
    state = out / "dN_100000" / "state.npz"
    deadline = time.monotonic() + 300
    while not state.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert state.exists(), "cycle 1 never finished"
    time.sleep(2.0)  # well inside cycle 2
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    with np.load(state) as st:
        assert int(st["cycle"]) == 1
    again = _run(case, out)  # without --resume: refused, nothing overwritten
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = _run(case, out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    a = pd.read_csv(tmp_path / "full" / "dN_100000" / "wear.csv")
    b = pd.read_csv(out / "dN_100000" / "wear.csv")
    assert np.array_equal(a["node"], b["node"])
    assert np.allclose(a["wear_mm"], b["wear_mm"], rtol=1e-6, atol=1e-9)
    ha = pd.read_csv(tmp_path / "full" / "dN_100000" / "history.csv")
    hb = pd.read_csv(out / "dN_100000" / "history.csv")
    assert list(hb["cycle"]) == [1, 2, 3]
    assert np.allclose(ha["max_wear_mm"], hb["max_wear_mm"], rtol=1e-6)


def test_resume_with_another_case_is_refused(tmp_path):
    case = _case(tmp_path, cycles=100_000)
    out = tmp_path / "run"
    first = _run(case, out)
    assert first.returncode == 0, first.stderr
    other = _case(tmp_path, cycles=100_000, name="other-case")
    text = other.read_text().replace("torque_Nm = 16.0", "torque_Nm = 12.0")
    other.write_text(text)
    res = _run(other, out, "--resume")
    assert res.returncode == 2
    assert "different case" in res.stderr and "Traceback" not in res.stderr


def test_paths_with_spaces_and_non_ascii(tmp_path):
    """ccx only ever sees the job name, so case and run folders may contain spaces and
    non-ASCII characters."""
    folder = tmp_path / "case folder ü"
    folder.mkdir()
    case = _case(folder, cycles=100_000)
    out = folder / "runs with spaces" / "Lauf ä"
    res = _run(case, out)
    assert res.returncode == 0, res.stderr
    prof = pd.read_csv(out / "dN_100000" / "wear.csv")
    assert prof["wear_mm"].max() > 0.0
