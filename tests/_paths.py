"""Paths of the repository's data, for tests (the tests folder is not a package, so the
installed gearwear_ccx is the one under test, not the source tree)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "cases"
DATA = Path(__file__).resolve().parent / "data"
