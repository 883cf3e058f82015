"""--dN auto: the increment rule (unit) and an adaptive run that lands on N (ccx)."""

import pytest

from gearwear_ccx.pipeline import AdaptiveIncrement

N = 1_000_000


def test_increment_from_the_secant_of_the_rate():
    """dN = 2 tol |r| / |r'| with |r'| = change since the first pass / cycles done."""
    rule = AdaptiveIncrement(tolerance=0.02, safety=1.0)
    # 100k cycles done, the rate changed 4 % since the first pass: dN = 0.04 / 0.04 * 100k
    assert rule.next_increment(50_000, 0.04, 100_000, N) == 100_000
    # twice the change: half of that
    assert rule.next_increment(50_000, 0.08, 100_000, N) == 50_000
    # the same change over twice the cycles is half the slope: twice the increment
    assert rule.next_increment(100_000, 0.04, 200_000, N) == 200_000


def test_increment_growth_and_cut_are_bounded():
    rule = AdaptiveIncrement(tolerance=0.02)
    assert rule.next_increment(50_000, 1e-6, 100_000, N) == 100_000  # at most 2x
    assert rule.next_increment(50_000, 0.0, 100_000, N) == 100_000
    assert rule.next_increment(40_000, 10.0, 100_000, N) == 10_000  # at least 1/4
    # never below the floor of N/100
    assert rule.next_increment(10_000, 10.0, 100_000, N) == 10_000


def test_last_steps_split_what_is_left_evenly():
    rule = AdaptiveIncrement()
    # 300k left with a wish of 200k: two steps of 150k, not 200k + 100k
    assert rule.clip(200_000, 700_000, N) == 150_000
    assert rule.clip(400_000, 700_000, N) == 300_000  # the last step ends exactly at N
    done, steps = 0, 0
    while done < N:
        done += rule.clip(70_001, done, N)
        steps += 1
    assert done == N and steps == 15
    assert rule.clip(100.0, 0, N) == 10_000  # the floor, N/100


@pytest.mark.parametrize("first", [1 / 16, 1 / 3])
def test_first_increment(first):
    rule = AdaptiveIncrement(first_fraction=first)
    dn = rule.clip(first * N, 0, N)
    assert abs(dn - first * N) <= 0.1 * first * N


@pytest.mark.ccx
def test_adaptive_run_lands_on_n_and_grows_its_increments(tmp_path):
    """--dN auto on a coarse seed variant: the increments add up to N exactly, start at
    N/16 and grow as the wear rate settles; history.csv records each update's dN and rate
    change, and the CLI names them."""
    import subprocess
    import sys

    import pandas as pd
    from _paths import CASES

    text = (CASES / "seed_pom_steel.toml").read_text()
    text += '\n[wear]\nband_step_fraction = 1.5\nbdm_solver = "scipy"\n'
    case = tmp_path / "auto.toml"
    case.write_text(text)
    res = subprocess.run([sys.executable, "-m", "gearwear_ccx.cli", "run", str(case), "--out",
                          str(tmp_path / "out"), "--dN", "auto", "--tolerance", "0.05",
                          "--quiet"], capture_output=True, text=True, timeout=900,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    hist = pd.read_csv(tmp_path / "out" / "dN_auto" / "history.csv")
    dn = hist["cycle_increment"].to_numpy()
    assert dn.sum() == N and hist["cycles_done"].iloc[-1] == N
    assert dn[0] == N // 16
    assert dn.max() >= 3 * dn[0]  # grew as the rate settled (measured 62.5k -> 205k)
    assert len(dn) <= 10  # fewer updates than Model 2
    assert hist["rate_change"].iloc[1:].notna().all()
    assert "dN = auto (62,500" in res.stdout
    assert (tmp_path / "out" / "wear_vs_vdi.png").is_file()


def test_adams_bashforth_step_is_second_order():
    """On dh/dN = c - lam h (wear that slows as the flank conforms), 10 and 20 steps of
    the loop's update: Euler's error halves, the Adams-Bashforth update's falls about 4x
    and is far smaller at 10 steps (the first step of both is Euler)."""
    import numpy as np

    from gearwear_ccx.pipeline import adams_bashforth_rate

    c, lam, n_total = 1.0, 2.0, 1.0
    exact = c / lam * (1 - np.exp(-lam * n_total))

    def integrate(steps: int, second_order: bool) -> float:
        dn = n_total / steps
        h, r_prev = 0.0, None
        for _ in range(steps):
            r = c - lam * h
            rate = r
            if second_order and r_prev is not None:
                rate = adams_bashforth_rate(np.array([r]), np.array([(r - r_prev) / dn]),
                                            dn)[0]
            h, r_prev = h + dn * rate, r
        return abs(h - exact) / exact

    e10, e20 = integrate(10, False), integrate(20, False)
    a10, a20 = integrate(10, True), integrate(20, True)
    assert e10 / e20 == pytest.approx(2.0, rel=0.1)
    assert a10 / a20 > 3.0
    assert a10 < 0.25 * e10
