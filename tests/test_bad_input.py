"""Bad input on the command line: one line naming the key, file or option, exit status 2,
no traceback (issue 5's list; the case-file keys are covered in test_case.py)."""

import pytest
from _cases import with_wear
from _paths import CASES
from click.testing import CliRunner

from gearwear_ccx.cli import main

SEED = (CASES / "seed_pom_steel.toml").read_text()


def _case(tmp_path, old=None, new=None, extra=""):
    text = SEED if old is None else SEED.replace(old, new)
    assert old is None or old in SEED
    path = tmp_path / "case.toml"
    path.write_text(with_wear(text, extra) if extra else text)
    return str(path)


def _check(res, *needles):
    assert res.exit_code == 2, res.output
    out = res.output.strip()
    assert len(out.splitlines()) == 1, out
    assert "Traceback" not in out
    for n in needles:
        assert n in out, out


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize(
    ("old", "new", "needles"),
    [
        ("teeth = 36\nprofile_shift = 0.0\nmaterial = \"POM\"",
         "teeth = 12\nprofile_shift = 0.0\nmaterial = \"POM\"", ("undercut", "profile_shift")),
        ("teeth = 36\nprofile_shift = 0.0\nmaterial = \"POM\"",
         "teeth = 10\nprofile_shift = 1.2\nmaterial = \"POM\"", ("pointed",)),
        ("face_width_mm = 14.0", "face_width_mm = 14.0\ncenter_distance_mm = 93.0",
         ("contact ratio",)),
        ("face_width_mm = 14.0", "face_width_mm = 14.0\ncenter_distance_mm = 89.0",
         ("center_distance_mm", "interfere")),
        ("helix_angle_deg = 0.0", "helix_angle_deg = 10.0", ("pair.helix_angle_deg",)),
        ('material = "steel"', 'material = "bronze"', ("gear.material", "bronze")),
        ("wear_coefficient_mm3_per_Nm = 3.4e-6", "wear_coefficient_mm3_per_Nm = 0.0",
         ("wear_coefficient_mm3_per_Nm must be > 0",)),
        ("cycles = 1_000_000", "cycles = -5", ("load.cycles",)),
        ("torque_Nm = 16.0", 'torque_Nm = "16 Nm"', ("load.torque_Nm must be a number",)),
        ("contact_size_mm = 0.045", "contact_size_mm = 0.0", ("mesh.contact_size_mm",)),
    ],
)
def test_bad_case_through_run(tmp_path, old, new, needles):
    res = invoke("run", _case(tmp_path, old, new), "--out", tmp_path / "out")
    _check(res, *needles)


def test_cycle_increment_not_dividing(tmp_path):
    res = invoke("run", _case(tmp_path), "--out", tmp_path / "o", "--dN", "300000")
    _check(res, "--dN 300000", "divide")
    res = invoke("run", _case(tmp_path, extra="cycle_increments = [300_000]"),
                 "--out", tmp_path / "o")
    _check(res, "wear.cycle_increments", "does not divide")
    res = invoke("run", _case(tmp_path), "--out", tmp_path / "o", "--dN", "lots")
    _check(res, "--dN 'lots'")


def test_output_folder_problems(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("")
    _check(invoke("run", _case(tmp_path), "--out", f), "is a file")
    # /proc refuses new folders even to root: stands for a folder without write permission
    _check(invoke("run", _case(tmp_path), "--out", "/proc/gearwear-out"), "cannot create")


def test_ccx_missing_or_not_calculix(tmp_path):
    _check(invoke("run", _case(tmp_path), "--out", tmp_path / "o", "--ccx",
                  tmp_path / "no-such-ccx"), "apt-get install calculix-ccx")
    fake = tmp_path / "ccx"
    fake.write_text("#!/bin/sh\necho hello\n")
    fake.chmod(0o755)
    _check(invoke("run", _case(tmp_path), "--out", tmp_path / "o2", "--ccx", fake),
           "CalculiX")


def test_missing_and_unreadable_case_files(tmp_path):
    _check(invoke("run", tmp_path / "nope.toml", "--out", tmp_path / "o"), "not found")
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    _check(invoke("vdi", empty), "[pair] section is missing")
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    _check(invoke("vdi", binary), "bin.toml")
