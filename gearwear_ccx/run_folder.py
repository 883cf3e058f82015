"""The run folder: what a wear run keeps on disk so that it can be resumed.

``run.json`` names the case fingerprint and the tool version; ``state.npz`` holds
everything the loop needs to continue after the last finished cycle (:class:`RunState`).
Every file is written aside and renamed into place, so a kill never leaves a
half-written one; ``work/`` holds the ccx decks of the cycle in progress.

A folder has one writer: ``run.lock`` is held with ``flock`` for as long as the run
goes. The kernel releases it when the process ends however it ends, so a lock left by a
killed run never blocks; a second run into a folder in use is refused at once.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import socket
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__
from .case import Case
from .errors import GearwearError, InputError
from .flank_wear import BodyWear, FlankOrigin, WearRate
from .mesh import GearMesh
from .records import CycleRecord
from .scene import PairState
from .wear import SurfaceChain


@dataclass(frozen=True)
class RunState:
    """The loop's state after a finished cycle (cycle 0: nothing done yet)."""

    cycle: int
    pair: PairState  # both bodies: meshes the next pass is solved on, their wear
    history: list[CycleRecord]
    vtu_files: list[tuple[int, str]]  # (load cycles done, file) per cycle
    ccx_runs: int
    hint: tuple[np.ndarray, np.ndarray] | None  # (g, elastic angle) of the last pass
    rate_first: WearRate | None  # the first pass's wear per load cycle (reference tooth)

    @classmethod
    def fresh(cls, pair: PairState) -> RunState:
        return cls(0, pair, [], [], 0, None, None)

    @property
    def done(self) -> int:
        """Load cycles done."""
        return self.history[-1].cycles_done if self.history else 0

    @property
    def last_increment(self) -> int:
        return self.history[-1].cycle_increment if self.history else 0

    def to_arrays(self) -> dict:
        pinion = self.pair.pinion
        out = dict(cycle=self.cycle, mesh_node_ids=pinion.mesh.node_ids,
                   coordinates=pinion.mesh.coordinates,
                   history=json.dumps([asdict(h) for h in self.history]),
                   vtu_files=json.dumps(self.vtu_files), ccx_runs=self.ccx_runs,
                   hint_g=self.hint[0], hint_angle=self.hint[1])
        if self.rate_first is not None:
            out.update(rate_first_s0=self.rate_first.s0_mm,
                       rate_first=self.rate_first.per_cycle_mm)
        for body in (self.pair.pinion, self.pair.gear):
            out.update(_body_arrays(body))
        return out

    @classmethod
    def from_arrays(cls, saved: dict) -> RunState:
        rate_first = (WearRate(saved["rate_first_s0"], saved["rate_first"])
                      if "rate_first" in saved else None)
        return cls(
            cycle=int(saved["cycle"]),
            pair=PairState(_body_from(saved, "pinion"), _body_from(saved, "gear")),
            history=[CycleRecord(**row) for row in json.loads(str(saved["history"]))],
            vtu_files=[tuple(v) for v in json.loads(str(saved["vtu_files"]))],
            ccx_runs=int(saved["ccx_runs"]), hint=(saved["hint_g"], saved["hint_angle"]),
            rate_first=rate_first,
        )


_PER_CHAIN = ("s0", "raw", "applied", "base_smoothed", "base_applied")


def _mesh_arrays(gm: GearMesh, prefix: str) -> dict:
    out = {f"{prefix}/name": np.str_(gm.name), f"{prefix}/center": np.asarray(gm.center),
           f"{prefix}/rotation_rad": gm.rotation_rad, f"{prefix}/node_ids": gm.node_ids,
           f"{prefix}/coordinates": gm.coordinates}
    for group in ("elements", "element_ids", "node_sets", "surfaces"):
        for key, arr in getattr(gm, group).items():
            out[f"{prefix}/{group}/{key}"] = arr
    return out


def _mesh_from(saved: dict, prefix: str) -> GearMesh:
    groups: dict[str, dict[str, np.ndarray]] = {
        g: {} for g in ("elements", "element_ids", "node_sets", "surfaces")}
    for key, arr in saved.items():
        if key.startswith(prefix + "/"):
            group, _, name = key[len(prefix) + 1:].partition("/")
            if group in groups and name:
                groups[group][name] = arr
    return GearMesh(str(saved[f"{prefix}/name"]), tuple(saved[f"{prefix}/center"].tolist()),
                    float(saved[f"{prefix}/rotation_rad"]), saved[f"{prefix}/node_ids"],
                    saved[f"{prefix}/coordinates"], groups["elements"],
                    groups["element_ids"], groups["node_sets"], groups["surfaces"])


def _split(flat: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    return list(np.split(flat, np.cumsum(sizes)[:-1]))


def _body_arrays(body: BodyWear) -> dict:
    """A body's wear state as named arrays: its base mesh whole (a re-mesh cannot be
    made again bit for bit), its chains, the per-node wear and the current coordinates."""
    p = body.role
    out = _mesh_arrays(body.base, f"{p}/base")
    out[f"{p}/coordinates"] = body.mesh.coordinates
    out[f"{p}/remeshes"] = body.remeshes
    out[f"{p}/chain_sizes"] = np.asarray(body.chain_sizes)
    out[f"{p}/chain_nodes"] = body.node_ids
    out[f"{p}/origin_sizes"] = np.asarray([len(s) for s in body.origin.s0])
    out[f"{p}/origin_xy"] = np.vstack(body.origin.xy)
    out[f"{p}/origin_s0"] = np.concatenate(body.origin.s0)
    for name in _PER_CHAIN:
        values = getattr(body, name)
        out[f"{p}/{name}"] = np.concatenate(values) if name == "s0" else np.vstack(values)
    return out


def _body_from(saved: dict, role: str) -> BodyWear:
    base = _mesh_from(saved, f"{role}/base")
    sizes = saved[f"{role}/chain_sizes"].tolist()
    chains = []
    for ids in _split(saved[f"{role}/chain_nodes"], sizes):
        segs = np.column_stack([np.arange(len(ids) - 1), np.arange(1, len(ids))])
        chains.append(SurfaceChain(node_ids=ids, segments=segs))
    origin_sizes = saved[f"{role}/origin_sizes"].tolist()
    origin = FlankOrigin(_split(saved[f"{role}/origin_xy"], origin_sizes),
                         _split(saved[f"{role}/origin_s0"], origin_sizes))
    per_chain = {name: _split(saved[f"{role}/{name}"], sizes) for name in _PER_CHAIN}
    mesh = replace(base, coordinates=saved[f"{role}/coordinates"])
    return BodyWear(role=role, origin=origin, base=base, chains=chains, mesh=mesh,
                    remeshes=int(saved[f"{role}/remeshes"]), **per_chain)


def run_fingerprint(case: Case, cycle_increment: int | dict | None) -> str:
    """Hash of everything that decides a run's results (the case and dN, or the adaptive
    settings), for --resume."""
    data = asdict(replace(case, source=None))
    del data["mesh"]["max_elements"]  # a guard, not a setting of the results
    text = json.dumps({"case": data, "dN": cycle_increment}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` beside ``path`` and rename it into place."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


class FolderInUse(InputError):
    """Another process is writing the run folder (exit 2: the user picks another)."""


class OutputError(GearwearError):
    """A file of the run folder could not be written (disk full, permissions)."""


LOCK_NAME = "run.lock"


def _lock(path: Path) -> int:
    """Hold ``path/run.lock`` (flock, exclusive, not waiting); the descriptor to release
    it with. The file names the holder, for the message a second run gets."""
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
        os.close(fd)
        raise FolderInUse(f"{path} is in use by another gearwear run ({holder}); wait "
                          "for it to finish, or give another --out") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"process {os.getpid()} on {socket.gethostname()}, since "
                  f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
    return fd


class RunFolder:
    """One wear run's folder, held by this process from :meth:`open` to :meth:`close`
    (or the end of a ``with`` block). :meth:`open` checks it against the run about to
    start: a fresh folder, or (with ``resume``) one this very case and increment left
    off."""

    def __init__(self, path: Path, fingerprint: str, saved: dict | None, lock_fd: int
                 ) -> None:
        self.path = path
        self.fingerprint = fingerprint
        self._saved = saved
        self._lock_fd = lock_fd

    @classmethod
    def open(cls, path: Path, fingerprint: str, resume: bool) -> RunFolder:
        path.mkdir(parents=True, exist_ok=True)
        fd = _lock(path)
        try:
            saved = _saved_state(path, fingerprint, resume)
            (path / "cycles").mkdir(exist_ok=True)
        except BaseException:
            os.close(fd)
            raise
        return cls(path, fingerprint, saved, fd)

    def close(self) -> None:
        """Release the folder (the lock file stays; a lock is its flock, not the file)."""
        if self._lock_fd >= 0:
            os.close(self._lock_fd)
            self._lock_fd = -1

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write_failed(self, err: OSError, cycles_saved: int) -> OutputError:
        """The error to stop a run with when a write failed: what, where, and that the
        finished cycles are safe."""
        what = f"{err.filename}: " if err.filename else ""
        return OutputError(f"could not write in {self.path} ({what}{err.strerror or err}); "
                           f"the {cycles_saved} finished cycle(s) before it are saved there: "
                           "free disk space (or fix the permissions) and continue with "
                           "--resume")

    def state(self, pair: PairState) -> RunState:
        """The state to start from: the saved one when resuming, else a fresh one on the
        unworn ``pair``."""
        if self._saved is None:
            return RunState.fresh(pair)
        return RunState.from_arrays(self._saved)

    def write_run_info(self, info: dict) -> None:
        atomic_write(self.path / "run.json", json.dumps(
            {"fingerprint": self.fingerprint, "version": __version__, **info}, indent=2))

    def save_state(self, state: RunState) -> None:
        """Write the cycle's state aside and rename it: a kill never leaves a
        half-written state behind."""
        path = self.path / "state.npz"
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("wb") as fh:
            np.savez(fh, **state.to_arrays())
        tmp.replace(path)

    def write_text(self, name: str, text: str) -> Path:
        atomic_write(self.path / name, text)
        return self.path / name

    def write_csv(self, name: str, frame: pd.DataFrame, float_format: str) -> Path:
        tmp = self.path / f"{name}.tmp"
        frame.to_csv(tmp, index=False, float_format=float_format)
        tmp.replace(self.path / name)
        return self.path / name

    def work_dir(self, name: str) -> Path:
        """A folder under work/ for the ccx runs of the cycle in progress."""
        return self.path / "work" / name

    def clear_work(self) -> None:
        shutil.rmtree(self.path / "work", ignore_errors=True)


def _saved_state(out_dir: Path, fingerprint: str, resume: bool) -> dict | None:
    """The saved state to resume from, or None for a fresh run; refuse a mismatch."""
    state_path = out_dir / "state.npz"
    run_json = out_dir / "run.json"
    if not state_path.is_file():
        return None
    with np.load(state_path, allow_pickle=False) as st:
        state = {k: st[k] for k in st.files}
    done = int(state["cycle"])
    if not resume:
        raise InputError(f"{out_dir} already holds a run with {done} finished cycle(s): pass "
                         "--resume to continue it, or give another --out")
    info = json.loads(run_json.read_text()) if run_json.is_file() else {}
    if info.get("fingerprint") != fingerprint:
        raise InputError(f"--resume: {out_dir} was run with a different case or cycle "
                         "increment; resume it with the case it was started with, or give "
                         "another --out")
    if info.get("version") != __version__:
        raise InputError(f"--resume: {out_dir} was run by gearwear {info.get('version')}, this "
                         f"is {__version__}; finish it with that version or start afresh")
    return state
