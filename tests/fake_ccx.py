#!/usr/bin/env python3
"""A stand-in for CalculiX ccx that fails on purpose, for the tests of failure paths.

    fake_ccx.py          ccx 2.20's usage line, exit status 201 (what find_ccx probes)
    fake_ccx.py -v       "This is Version 2.20", exit status 201
    fake_ccx.py -i JOB   run JOB in the current directory as the control says

Control, the first one found: ``fake_ccx.json`` in the job's directory; the JSON file
named by ``FAKE_CCX_CONTROL`` (give it to the subprocess only, e.g. through run_ccx's
``environ``); ``FAKE_CCX_MODE`` (one mode for every job); else "ok". A control file is

    {"rules": [{"match": "pos_003", "attempts": [1, 2], "mode": "diverge"}],
     "default": "ok"}

A rule applies when the regular expression ``match`` (default: any) is found in the
job's path (directory/JOB) and the attempt, the count of calls in that directory (1 for
the first), is in ``attempts`` (default: every attempt); the first rule that applies
decides, otherwise ``default``. Each call appends "attempt mode" to ``.fake_ccx_calls``
in the job's directory. Modes:

* ``ok``: the real ccx (``FAKE_CCX_REAL``, else ``ccx`` on PATH) takes over the process;
* ``diverge``: the end of ccx 2.20's log when an increment is cut back too often, ending
  with "*ERROR: too many cutbacks", and its exit status 201;
* ``hang``: prints ccx's banner, then sleeps until killed;
* ``contact-lost``: a contact step that finds contact, then a load step whose iterations
  find no contact spring element (as ccx 2.20 did on a deep-worn seed position, 360 of
  them before it failed), one every 10 ms until killed;
* ``exit201``: an input error as ccx reports one ("*ERROR reading ..."), exit status 201;
* ``truncated-frd``: the real ccx, then the .frd cut to its first half (no end record),
  ccx's exit status kept: the run looks finished and the results are damaged.

Only the standard library: the script runs under any python3, outside the package's venv.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

MODES = ("ok", "diverge", "hang", "exit201", "truncated-frd", "contact-lost")
BANNER = """
************************************************************

CalculiX Version 2.20, Copyright(C) 1998-2022 Guido Dhondt
CalculiX comes with ABSOLUTELY NO WARRANTY. This is free
software, and you are welcome to redistribute it under
certain conditions, see gpl.htm

************************************************************
"""
# the end of ccx 2.20's log for a seed position at 1720 N m that cut back too often
CUTBACKS = """ STEP            1

 Static analysis was selected

 increment 1 attempt 1
 increment size= 1.000000e+00
 sum of previous increments=0.000000e+00
 actual step time=1.000000e+00
 actual total time=1.000000e+00

 iteration 1

 Number of contact spring elements=0

 Factoring the system of equations using the symmetric spooles solver

 largest residual force= 45197.923558 in node 2757 and dof 1
 largest increment of disp= 2.104829e+12

divergence allowed: number of contact elements stabilized
maximum number of iterations for face-to-face contact reached
 the increment size is decreased to 3.125000e-02
 the increment is reattempted


 reducing the constant stiffnesses by a factor of 100


 *ERROR: too many cutbacks
 best solution and residuals are in the frd file

"""


def _iteration(n: int, springs: int) -> str:
    """One Newton iteration as ccx 2.20 prints it (contact springs, then the residual)."""
    return (f"\n iteration {n}\n\n Number of contact spring elements={springs}\n\n"
            " largest residual force= 0.000000 in node 548 and dof 2\n"
            f" largest increment of disp= {3.8e-1 if springs else 5.8e12:e}\n")


INPUT_ERROR = """
 *ERROR reading *SOLID SECTION: nonexistent material

 *ERROR in calinput: no material was assigned
        to element            1
"""


def _real_ccx() -> str:
    real = os.environ.get("FAKE_CCX_REAL") or shutil.which("ccx")
    if not real or Path(real).resolve() == Path(__file__).resolve():
        sys.exit("fake_ccx: no real ccx (set FAKE_CCX_REAL or put ccx on PATH)")
    return real


def _die_with_parent() -> None:
    """Linux: deliver SIGKILL to this child when its parent dies (prctl PR_SET_PDEATHSIG)."""
    import ctypes

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)


def _control(job_dir: Path) -> dict:
    local = job_dir / "fake_ccx.json"
    if local.is_file():
        return json.loads(local.read_text())
    named = os.environ.get("FAKE_CCX_CONTROL")
    if named:
        return json.loads(Path(named).read_text())
    return {"default": os.environ.get("FAKE_CCX_MODE", "ok")}


def choose_mode(control: dict, job_path: str, attempt: int) -> str:
    """The mode of one call: the first rule that applies, else the control's default."""
    for rule in control.get("rules", []):
        if re.search(rule.get("match", ""), job_path) and attempt in rule.get(
                "attempts", [attempt]):
            return rule["mode"]
    return control.get("default", "ok")


def _say(text: str) -> None:
    sys.stdout.write(text)
    sys.stdout.flush()


def install(folder: Path) -> Path:
    """Copy this script into ``folder`` as an executable stand-in; return its path."""
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / "fake_ccx"
    shutil.copy(__file__, target)
    target.chmod(0o755)
    return target


def write_control(path: Path, rules: list[dict], default: str = "ok") -> Path:
    """Write a control file (see the module docstring) and return its path."""
    for rule in rules:
        if rule["mode"] not in MODES:
            raise ValueError(f"unknown mode {rule['mode']!r}; known: {', '.join(MODES)}")
    path.write_text(json.dumps({"rules": rules, "default": default}, indent=1))
    return path


def main(argv: list[str]) -> int:
    if not argv:
        _say("Usage: CalculiX.exe -i jobname\n")
        return 201
    if argv == ["-v"]:
        _say("\nThis is Version 2.20\n\n")
        return 201
    if len(argv) != 2 or argv[0] != "-i":
        _say(f"fake_ccx: expected -i JOB, got {' '.join(argv)}\n")
        return 201
    job = argv[1]
    job_dir = Path.cwd()
    calls = job_dir / ".fake_ccx_calls"
    attempt = 1 + (len(calls.read_text().splitlines()) if calls.is_file() else 0)
    mode = choose_mode(_control(job_dir), f"{job_dir}/{job}", attempt)
    if mode not in MODES:
        _say(f"fake_ccx: unknown mode {mode!r}; known: {', '.join(MODES)}\n")
        return 2
    with calls.open("a") as fh:
        fh.write(f"{attempt} {mode}\n")
    if mode == "ok":
        real = _real_ccx()
        os.execv(real, [real, *argv])
    _say(BANNER)
    if mode == "diverge":
        _say(CUTBACKS)
        return 201
    if mode == "exit201":
        _say(INPUT_ERROR)
        return 201
    if mode == "hang":
        while True:
            time.sleep(3600)
    if mode == "contact-lost":  # the seed's 0, 2335, ..., 803 in the contact step
        for n, springs in enumerate((0, 2335, 1689, 803), start=1):
            _say(_iteration(n, springs))
        _say("\n convergence\n\n increment 1 attempt 1\n actual total time=2.000000e+00\n")
        n = 0
        while True:
            n += 1
            _say(_iteration(n, 0))
            time.sleep(0.01)
    # truncated-frd: the real ccx as a child that dies with this process (run_ccx's
    # timeout kills only the process it started)
    status = subprocess.run([_real_ccx(), *argv], check=False,
                            preexec_fn=_die_with_parent).returncode
    frd = job_dir / f"{job}.frd"
    if frd.is_file():
        data = frd.read_bytes()
        frd.write_bytes(data[: len(data) // 2])
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
