"""PNG pictures of meshes and wear profiles (matplotlib, no screen needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # batch runs and CI have no display

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ..gear.geometry import (  # noqa: E402
    PairGeometry,
    mesh_angles,
    pair_geometry,
    place,
    sector_outline,
)
from ..model.mesh import GearMesh, PairMesh  # noqa: E402
from ..standards.root_stress import critical_section  # noqa: E402
from ..standards.vdi2736 import VdiResult  # noqa: E402
from ..wear.profiles import body_rows  # noqa: E402

_EDGES = {3: [(0, 1), (1, 2), (2, 0)], 4: [(0, 1), (1, 2), (2, 3), (3, 0)]}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def _flank_rows(profile):
    """Rows of a wear.csv profile on the involute (VDI defined there), ordered by g."""
    return profile[np.isfinite(profile["vdi_wear_mm"])].sort_values("g_mm")


def _element_segments(gm: GearMesh) -> np.ndarray:
    """Element edges as straight segments through the mid-side nodes where present."""
    segs = []
    index = {int(n): i for i, n in enumerate(gm.node_ids)}
    xy = gm.coordinates
    for tname, conn in gm.elements.items():
        nc = 3 if tname.startswith("tri") else 4
        local = np.vectorize(index.__getitem__)(conn)
        for k, (a, b) in enumerate(_EDGES[nc]):
            if conn.shape[1] > nc:
                m = nc + k
                segs.append(np.stack([xy[local[:, a]], xy[local[:, m]]], axis=1))
                segs.append(np.stack([xy[local[:, m]], xy[local[:, b]]], axis=1))
            else:
                segs.append(np.stack([xy[local[:, a]], xy[local[:, b]]], axis=1))
    return np.concatenate(segs, axis=0)


def plot_pair_mesh(pair_mesh: PairMesh, geo: PairGeometry, path: str | Path,
                   title: str = "") -> Path:
    """Both gear sectors in mesh; right panel zooms on the contact with the fine band."""
    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5))
    colors = {"PINION": "tab:gray", "GEAR": "tab:green"}
    loa = geo.line_of_action
    pts = geo.point_on_line_of_action(
        [loa.g_A_mm, loa.g_B_mm, loa.g_C_mm, loa.g_D_mm, loa.g_E_mm])
    for ax in axes:
        for gm in pair_mesh.gears:
            ax.add_collection(LineCollection(_element_segments(gm), colors=colors[gm.name],
                                             linewidths=0.25))
            flank = gm.node_sets["FLANKS"]
            idx = np.searchsorted(gm.node_ids, flank)
            ax.plot(gm.coordinates[idx, 0], gm.coordinates[idx, 1], ".", ms=1.0,
                    color="tab:red")
        ax.plot(pts[[0, -1], 0], pts[[0, -1], 1], "-", color="tab:blue", lw=0.8)
        for label, p in zip("ABCDE", pts, strict=True):
            ax.plot(*p, "o", color="tab:blue", ms=3)
            ax.annotate(label, p, textcoords="offset points", xytext=(4, -10), fontsize=9,
                        color="tab:blue")
        ax.set_aspect("equal")
        ax.set_xlabel("x / mm")
        ax.set_ylabel("y / mm")
    allxy = np.vstack([gm.coordinates for gm in pair_mesh.gears])
    axes[0].set_xlim(allxy[:, 0].min() - 1, allxy[:, 0].max() + 1)
    axes[0].set_ylim(allxy[:, 1].min() - 1, allxy[:, 1].max() + 1)
    c = pts[2]
    half = max(2.5 * geo.pinion.module_mm, 0.6 * (loa.g_E_mm - loa.g_A_mm))
    axes[1].set_xlim(c[0] - half, c[0] + half)
    axes[1].set_ylim(c[1] - half, c[1] + half)
    counts = pair_mesh.counts()
    axes[0].set_title(title or "gear pair mesh")
    axes[1].set_title(f"contact zone: {counts['elements']} elements, {counts['nodes']} "
                      f"nodes; fine {pair_mesh.settings.contact_size_mm:g} mm on the "
                      "active flanks (red)", fontsize=9)
    return _save(fig, path)


def plot_vdi_wear(result: VdiResult, geo: PairGeometry, path: str | Path,
                  title: str = "", gear: VdiResult | None = None) -> Path:
    """VDI 2736 local wear along the path of contact (seed eq. 7) with rigid load sharing;
    with ``gear``, the gear flank's beside the pinion's (both against g on the same line)."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    # one body: the default colours, as before; two: one colour per body
    styles = [(result, "", None, "k")] if gear is None else [
        (result, "pinion: ", "C0", "C0"), (gear, "gear: ", "C1", "C1")]
    for res, who, color, c_mean in styles:
        prof = res.profile
        ax.plot(prof["g_mm"], prof["wear_mm"] * 1000, color=color,
                label=f"{who}VDI 2736 local wear, one pair (eq. 7)")
        ax.plot(prof["g_mm"], prof["wear_shared_mm"] * 1000, "--", color=color,
                label=f"{who}with rigid load sharing")
        ax.axhline(res.mean_wear_mm * 1000, color=c_mean, lw=0.8, ls=":",
                   label=f"{who}mean wear W_m = {res.mean_wear_mm * 1000:.1f} um")
    for label, g in geo.line_of_action.as_dict().items():
        ax.axvline(g, color="0.7", lw=0.6)
        ax.text(g, ax.get_ylim()[1] * 0.97, label, ha="center", va="top", fontsize=9)
    ax.set_xlabel("g: distance from T1 along the line of action / mm")
    ax.set_ylabel("wear depth / um")
    ax.set_title(title or (f"VDI 2736 wear of the pinion after {result.cycles:,} cycles"
                           if gear is None else "VDI 2736 wear of the pinion and the gear "
                           f"after {result.cycles:,} pinion cycles"))
    ax.legend(fontsize=8)
    return _save(fig, path)


def _bodies(profiles: dict) -> list[str]:
    first = next(iter(profiles.values()))
    if "body" not in first.columns:
        return ["pinion"]
    return [b for b in ("pinion", "gear") if (first["body"] == b).any()]


def plot_run(case, out_dir: str | Path, model_dirs: list[Path]) -> list[Path]:
    """Seed Figs. 10, 11 and 8: wear along the flank FE against VDI, with and without
    smoothing, and the worn against the original tooth (a panel per wearing body)."""
    import pandas as pd

    out_dir = Path(out_dir)
    profiles = {d.name: pd.read_csv(d / "wear.csv") for d in model_dirs
                if (d / "wear.csv").is_file()}
    if not profiles:
        return []
    geo = pair_geometry(case.pair)
    written = [plot_wear_against_vdi(case, profiles, out_dir / "wear_vs_vdi.png"),
               plot_smoothing(profiles, out_dir / "smoothing.png")]
    for d in model_dirs:
        if d.name in profiles:
            written.append(plot_worn_tooth(profiles[d.name], geo, case.mesh,
                                           d / "worn_tooth.png", f"{case.name}, {d.name}"))
        for drawn in (plot_transmission(d, geo, f"{case.name}, {d.name}: transmission error"),
                      plot_root_stress(d, geo, f"{case.name}, {d.name}: tooth root stress")):
            if drawn is not None:
                written.append(drawn)
    return written


def _panels(n: int, width: float = 8.0, height: float = 4.5):
    fig, axes = plt.subplots(1, n, figsize=(width * n, height), squeeze=False)
    return fig, list(axes[0])


def plot_wear_against_vdi(case, profiles: dict, path: Path) -> Path:
    """Seed Fig. 10: FE wear of each model along the path of contact against VDI 2736,
    one panel per wearing body (g on the same axis for both)."""
    bodies = _bodies(profiles)
    fig, axes = _panels(len(bodies))
    for ax, body in zip(axes, bodies, strict=True):
        flank = _flank_rows(body_rows(next(iter(profiles.values())), body))
        ax.plot(flank["g_mm"], flank["vdi_wear_mm"] * 1e3, "k--", label="VDI 2736 (eq. 7)")
        for name, prof in profiles.items():
            p = _flank_rows(body_rows(prof, body))
            ax.plot(p["g_mm"], p["wear_mm"] * 1e3, label=f"FE, {name.replace('_', ' = ')}")
        ax.set_xlabel("g: distance from T1 along the line of action / mm")
        ax.set_ylabel("wear depth / um")
        ax.set_title(f"{case.name}: {body} flank after {case.cycles:,} pinion cycles, FE "
                     "against VDI 2736", fontsize=10)
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_smoothing(profiles: dict, path: Path) -> Path:
    """Seed Fig. 11: the applied (smoothed) wear against the unsmoothed accumulated wear."""
    bodies = _bodies(profiles)
    fig, axes = _panels(len(bodies))
    for ax, body in zip(axes, bodies, strict=True):
        for name, prof in profiles.items():
            p = _flank_rows(body_rows(prof, body))
            line, = ax.plot(p["g_mm"], p["wear_mm"] * 1e3, label=f"{name}: smoothed (applied)")
            ax.plot(p["g_mm"], p["wear_raw_mm"] * 1e3, ":", color=line.get_color(),
                    label=f"{name}: without smoothing")
        ax.set_xlabel("g / mm")
        ax.set_ylabel("wear depth / um")
        ax.set_title(f"{body} flank with and without smoothing", fontsize=10)
        ax.legend(fontsize=8)
    return _save(fig, path)


def wear_magnification(max_wear_mm: float, shown_mm: float = 0.5) -> float:
    """A round factor (1, 2, 5 x 10^k) that draws the largest wear about ``shown_mm``
    deep; 1 (true scale) once the wear itself is that deep."""
    if max_wear_mm <= 0.0 or max_wear_mm >= shown_mm:
        return 1.0
    want = shown_mm / max_wear_mm
    decade = 10.0 ** np.floor(np.log10(want))
    return float(max(f * decade for f in (1.0, 2.0, 5.0, 10.0) if f * decade <= want))


def tooth_outlines(geo: PairGeometry, n_teeth: int, body: str = "pinion") -> list[np.ndarray]:
    """The unworn teeth of a body's sector in the wear model as polylines (mm, pair frame
    at roll 0: the frame of wear.csv)."""
    gear = geo.gear if body == "gear" else geo.pinion
    rim = gear.root_radius_mm - gear.module_mm
    angles = mesh_angles(geo, 0.0)
    angle, center = ((angles[1], (geo.center_distance_mm, 0.0)) if body == "gear"
                     else (angles[0], (0.0, 0.0)))
    curves = sector_outline(gear, n_teeth, rim, teeth_offset=-((n_teeth - 1) // 2))
    teeth = sorted({c.tooth for c in curves if c.kind not in ("side", "rim")})
    out = []
    for k in teeth:
        pts = [c.points for c in curves if c.tooth == k and c.kind not in ("side", "rim")]
        out.append(place(np.vstack(pts), angle, center))
    return out


def plot_worn_tooth(profile, geo: PairGeometry, mesh_settings, path: Path,
                    title: str = "") -> Path:
    """Seed Fig. 8: each wearing body's original tooth and its worn active flank at true
    scale (equal axes, mm), the wear drawn magnified by a round factor the legend states."""
    bodies = _bodies({"": profile})
    fig, axes = _panels(len(bodies), 6.5, 6.5)
    scale = wear_magnification(float(profile["wear_mm"].max()))
    worn_label = ("worn flank (true scale)" if scale == 1.0
                  else f"worn flank, wear magnified x {scale:g}")
    for ax, body in zip(axes, bodies, strict=True):
        rows = body_rows(profile, body)
        flank = rows[np.isfinite(rows["vdi_wear_mm"])].sort_values(["chain", "arc_length_mm"])
        n_teeth = mesh_settings.gear_teeth if body == "gear" else mesh_settings.pinion_teeth
        for k, outline in enumerate(tooth_outlines(geo, n_teeth, body)):
            ax.plot(outline[:, 0], outline[:, 1], "k-", lw=0.8,
                    label=f"original {body} tooth" if k == 0 else None)
        for k, (_, tooth) in enumerate(flank.groupby("chain")):
            ax.plot(tooth["x_mm"] + scale * tooth["wear_x_mm"],
                    tooth["y_mm"] + scale * tooth["wear_y_mm"], "r-", lw=1.2,
                    label=worn_label if k == 0 else None)
        ax.set_aspect("equal")
        ax.set_xlabel("x / mm")
        ax.set_ylabel("y / mm")
        ax.legend(fontsize=8, loc="best")
        ax.set_title((title + ": " if title else "") + f"worn against original {body} tooth",
                     fontsize=10)
    return _save(fig, path)


def plot_life(out_dir: Path, geo: PairGeometry, case, result, history,
              skip: Sequence[str] = ()) -> Path:
    """life.png: wear depth against load cycles (FE maximum, flank mean, at the pitch point
    and near the root; VDI 2736's lines; the limit and the lives marked) and the worn
    flank at several stages of life over the original tooth (true scale, mm)."""
    out_dir = Path(out_dir)
    root = any(np.isfinite(getattr(h, "root_stress_MPa", np.nan)) for h in history)
    fig, axes = plt.subplots(1, 3 if root else 2, figsize=(19 if root else 13, 5.5),
                             gridspec_kw={"width_ratios": [1.4, 1.0, 1.1][:3 if root else 2]})
    _plot_wear_to_limit(axes[0], case, result, history)
    _plot_worn_stages(axes[1], out_dir, geo, case, history, skip)
    if root:
        _plot_root_over_life(axes[2], result, history)
    return _save(fig, out_dir / "life.png")


def _plot_root_over_life(ax, result, history) -> None:
    """life.png's right panel: the largest tensile root stress of each pass against load
    cycles (at the cycles its update started from), and Miner's sum of the root."""
    start = np.array([0.0] + [h.cycles_done for h in history[:-1]])
    ax.plot(start, [h.root_stress_MPa for h in history], "k-o", ms=3,
            label="FE root stress, pinion (largest of the pass)")
    gear = np.array([h.gear_root_stress_MPa for h in history])
    if np.isfinite(gear).any():
        ax.plot(start, gear, "k--", lw=1, label="FE root stress, gear")
    ax.set_xlabel("load cycles of the pinion")
    ax.set_ylabel("root stress / MPa (plane strain, tension)")
    ax.set_ylim(bottom=0.0)
    damage = getattr(result, "root_damage_by_update", [])
    if damage:
        twin = ax.twinx()
        ends = [h.cycles_done for h in history]
        twin.plot([0.0, *ends], [0.0, *damage], "m-", lw=1.5, label="root damage (Miner)")
        twin.set_ylabel("Miner's sum of the root", color="m")
        twin.set_ylim(0, max(1.05, 1.1 * max(damage)) if max(damage) > 0.5 else
                      1.2 * max(damage) or 1.0)
        twin.legend(fontsize=7, loc="lower right")
    ax.set_title(f"root: {result.root_rating[:70]}", fontsize=8)
    ax.legend(fontsize=7, loc="upper left")


def _life_series(history, column: str) -> np.ndarray:
    """One wear criterion of a life's history in um, from 0 before the first cycle."""
    return np.array([0.0] + [getattr(h, column) for h in history]) * 1e3


def _plot_wear_to_limit(ax, case, result, history) -> None:
    """life.png's left panel: the FE wear criteria against load cycles beside VDI 2736's
    straight lines, up to the wear limit, so the FE and VDI lives read side by side."""
    n = np.array([0.0] + [h.cycles_done for h in history])
    ax.plot(n, _life_series(history, "max_wear_mm"), "r-o", ms=3,
            label="FE maximum on the active flank")
    ax.plot(n, _life_series(history, "mean_wear_mm"), "b-o", ms=3, label="FE flank mean")
    ax.plot(n, _life_series(history, "pitch_wear_mm"), "g-", lw=1,
            label="FE at the pitch point C")
    ax.plot(n, _life_series(history, "root_wear_mm"), "m-", lw=1,
            label="FE near the root (band start)")
    if result.by_body:  # both flanks wear: the gear's criteria too
        ax.plot(n, _life_series(history, "gear_max_wear_mm"), "r-.", lw=1.2,
                label="FE maximum, gear flank")
        ax.plot(n, _life_series(history, "gear_mean_wear_mm"), "b-.", lw=1.2,
                label="FE flank mean, gear")
    end = max(n[-1], result.life_cycles_vdi_max)
    limit_um = _plot_vdi_and_lives(ax, result, end)
    ax.set_xlim(0, end)
    ax.set_ylim(0, 1.3 * max(limit_um, float(_life_series(history, "max_wear_mm").max())))
    ax.set_xlabel("load cycles of the pinion")
    ax.set_ylabel("wear depth / um")
    ax.set_title(f"{case.name}: wear to the limit (lives: FE triangles, VDI circles)",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper left")


def _plot_vdi_and_lives(ax, result, end: float) -> float:
    """VDI 2736's wear (linear in the load cycles), the wear limit and each life that falls
    within ``end`` cycles marked on it (FE triangles, VDI circles); the limit in um."""
    limit_um = result.wear_limit_mm * 1e3
    line = np.array([0.0, end])
    ax.plot(line, limit_um * line / result.life_cycles_vdi_max, "r--", lw=1,
            label="VDI 2736 maximum (eq. 7)")
    ax.plot(line, limit_um * line / result.life_cycles_vdi_mean, "b--", lw=1,
            label="VDI 2736 mean W_m")
    ax.axhline(limit_um, color="k", lw=1.2, label=f"wear limit {result.wear_limit_mm:g} mm")
    marks = ((result.life_cycles_fe_max, "r", "v"), (result.life_cycles_fe_mean, "b", "v"),
             (result.life_cycles_vdi_max, "r", "o"), (result.life_cycles_vdi_mean, "b", "o"))
    for life, color, marker in marks:
        if life is not None and life <= end:
            ax.plot([life], [limit_um], marker, color=color, ms=8,
                    mfc=color if marker == "v" else "none")
    return limit_um


def _plot_worn_stages(ax2, out_dir: Path, geo: PairGeometry, case, history,
                      skip: Sequence[str]) -> None:
    """life.png's right panel: the worn pinion flank at a few stages of life (profiles
    found damaged left out) over the original tooth, at true scale, to show how the
    flank's shape goes."""
    import pandas as pd

    stages = _life_stages(out_dir, len(history), skip)
    for k, outline in enumerate(tooth_outlines(geo, case.mesh.pinion_teeth)):
        ax2.plot(outline[:, 0], outline[:, 1], "k-", lw=0.8,
                 label="original tooth" if k == 0 else None)
    colors = plt.cm.viridis(np.linspace(0.15, 0.9, max(1, len(stages))))
    for color, cycle in zip(colors, stages, strict=False):
        prof = body_rows(pd.read_csv(out_dir / "cycles" / f"wear_{cycle:03d}.csv"))
        flank = prof[np.isfinite(prof["vdi_wear_mm"])].sort_values(["chain", "arc_length_mm"])
        done = history[cycle - 1].cycles_done
        for j, (_, rows) in enumerate(flank.groupby("chain")):
            ax2.plot(rows["x_mm"] + rows["wear_x_mm"], rows["y_mm"] + rows["wear_y_mm"], "-",
                     color=color, lw=1.1, label=f"{done:,.0f} cycles" if j == 0 else None)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x / mm")
    ax2.set_ylabel("y / mm")
    ax2.set_title("worn flank at stages of life (true scale)", fontsize=10)
    ax2.legend(fontsize=7, loc="best")


def plot_transmission(run_dir: Path, geo: PairGeometry, title: str) -> Path | None:
    """te.png of a run folder with cycles/te_NNN.csv: the loaded transmission error along
    the line of action over g (the unworn pass, the last and up to three between) and the
    load share of each pinion tooth in the first and the last pass; A to E marked."""
    import pandas as pd

    run_dir = Path(run_dir)
    files = sorted((run_dir / "cycles").glob("te_*.csv"))
    if not files:
        return None
    picks = sorted({0, len(files) - 1, *np.linspace(0, len(files) - 1, 5).round().astype(int)})
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7.5), sharex=True)
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, len(picks)))
    for color, k in zip(colors, picks, strict=True):
        te = pd.read_csv(files[k])
        label = "unworn" if k == 0 else f"pass {k + 1}"
        ax.plot(te["g_mm"], te["te_um"], "-", color=color, lw=1.2, label=label)
        if k in (0, len(files) - 1):
            shares = [c for c in te.columns if c.startswith("share_")]
            for j, col in enumerate(shares):
                ax2.plot(te["g_mm"], te[col], "-" if k == 0 else "--", color=f"C{j}",
                         lw=1.1, label=f"tooth {col[len('share_'):]}, {label}")
    for a in (ax, ax2):
        for name, g in geo.line_of_action.as_dict().items():
            a.axvline(g, color="0.6", lw=0.6)
            if a is ax:
                a.text(g, 1.0, name, transform=a.get_xaxis_transform(), ha="center",
                       va="bottom", fontsize=8)
    ax.set_ylabel("loaded transmission error / um (along the line of action)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)
    ax2.set_xlabel("g of the reference tooth / mm")
    ax2.set_ylabel("load share")
    ax2.legend(fontsize=7, ncol=2)
    return _save(fig, run_dir / "te.png")


def plot_root_stress(run_dir: Path, geo: PairGeometry, title: str) -> Path | None:
    """root.png of a run folder with cycles/root_NNN.csv: each tooth's largest tensile
    stress on its loaded root fillet (and its largest compression on the other) along the
    reference tooth's g, the unworn pass against the last, A to E marked; below, with
    cycles/fillet_NNN.csv, the pass's extreme stress along the pinion's fillets against
    the height above the root circle, ISO 6336-3's 30-degree section marked."""
    import pandas as pd

    run_dir = Path(run_dir)
    files = sorted((run_dir / "cycles").glob("root_*.csv"))
    if not files:
        return None
    picks = ((0, "-"), (len(files) - 1, "--"))[: 1 if len(files) == 1 else 2]
    fig, (ax, low) = plt.subplots(2, 1, figsize=(8, 8.5))
    for k, style in picks:
        _root_along_path(ax, pd.read_csv(files[k]), style,
                         "unworn" if k == 0 else f"pass {k + 1}")
    for name, g in geo.line_of_action.as_dict().items():
        ax.axvline(g, color="0.6", lw=0.6)
        ax.text(g, 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                fontsize=8)
    ax.axhline(0.0, color="0.3", lw=0.6)
    ax.set_xlabel("g of the reference tooth / mm")
    ax.set_ylabel("root stress / MPa (thin: compression on the other fillet)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    for k, style in picks:
        path = run_dir / "cycles" / files[k].name.replace("root_", "fillet_")
        if path.is_file():
            _root_along_fillet(low, pd.read_csv(path), geo, style,
                               "unworn" if k == 0 else f"pass {k + 1}")
    low.axhline(0.0, color="0.3", lw=0.6)
    low.set_xlabel("pinion fillet: height above the root circle / mm")
    low.set_ylabel("extreme over the pass / MPa")
    if low.has_data():
        low.legend(fontsize=7, ncol=2)
    return _save(fig, run_dir / "root.png")


def _root_along_path(ax, root, style: str, label: str) -> None:
    """Each tooth's loaded-fillet tension (and other-fillet compression, thin) by g."""
    tension = [c for c in root.columns if c.endswith("_tension_MPa")]
    for j, col in enumerate(tension):
        tooth = col[: -len("_tension_MPa")].replace("_", " tooth ", 1)
        ax.plot(root["g_mm"], root[col], style, color=f"C{j}", lw=1.2,
                label=f"{tooth}, tension, {label}")
        squeeze = col.replace("_tension_MPa", "_compression_MPa")
        if squeeze in root.columns:
            ax.plot(root["g_mm"], root[squeeze], style, color=f"C{j}", lw=0.7, alpha=0.6)


def _root_along_fillet(ax, nodes, geo: PairGeometry, style: str, label: str) -> None:
    """The reference tooth's pinion fillets by height above the root circle: the loaded
    side's largest tension, the other side's largest compression (thin), and the height
    where the half-thickness is ISO 6336-3's s_Fn / 2 on the loaded side."""
    gear = geo.pinion
    mine = nodes[(nodes["body"] == "pinion") & (nodes["tooth"].astype(str) == "0")]
    for side, lw in (("loaded", 1.4), ("other", 0.8)):
        rows = mine[mine["side"] == side].sort_values("r_mm")
        if rows.empty:
            continue
        height = rows["r_mm"] - gear.root_radius_mm
        ax.plot(height, rows["stress_MPa"], style, color="C0" if side == "loaded" else "C3",
                lw=lw, label=f"{side} fillet, {label}")
        if side == "loaded" and style == "-":
            half = rows["r_mm"] * np.sin(np.radians(rows["angle_deg"]))
            target = 0.5 * critical_section(gear).thickness_modules * gear.module_mm
            order = np.argsort(half.to_numpy())
            at = float(np.interp(target, half.to_numpy()[order], height.to_numpy()[order]))
            ax.axvline(at, color="0.5", lw=0.7, ls=":")
            ax.text(at, 1.0, "30° section", transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=8)


def plot_face(out_dir: Path, geo: PairGeometry, summary, title: str) -> Path:
    """face.png from face.csv: the load per unit length across the face at the positions
    nearest A, B, C, D and E, and K_Hbeta along the path with ISO 6336-1's (and its
    formula with the model's own stiffness)."""
    import pandas as pd

    out_dir = Path(out_dir)
    table = pd.read_csv(out_dir / "face.csv")
    fig, (top, low) = plt.subplots(2, 1, figsize=(8, 8.5))
    g_all = np.unique(table["g_mm"].to_numpy())
    for j, (name, g) in enumerate(geo.line_of_action.as_dict().items()):
        at = g_all[int(np.argmin(np.abs(g_all - g)))]
        rows = table[table["g_mm"] == at]
        for k, (_, pair) in enumerate(rows.groupby("pair")):  # a helical pair: per pair
            top.plot(pair["z_mm"], pair["load_N_per_mm"], "-", color=f"C{j}",
                     label=None if k else f"near {name} (g = {at:.2f} mm)")
    top.set_xlabel("z across the face / mm")
    top.set_ylabel("load per unit length / (N/mm)")
    top.set_title(title, fontsize=10)
    top.legend(fontsize=7)
    low.plot(summary.g_mm, summary.face_load_factor, "o-", ms=3,
             label="sections (FE): largest load per unit length over the mean")
    deviation = (summary.helix or {}).get("deviation_factor")
    if deviation is not None:  # a helical pair's: over the aligned face's largest
        low.plot(summary.g_mm, deviation, "^-", ms=3,
                 label="the deviations' own: largest over the aligned face's largest")
    formula = np.asarray(summary.formula_with_model_stiffness, dtype=float)
    if np.isfinite(formula).any():
        low.plot(summary.g_mm, formula, "s--", ms=3,
                 label="ISO 6336-1's formula, the model's own stiffness")
    if summary.iso_face_load_factor is not None:
        low.axhline(summary.iso_face_load_factor, color="k", lw=0.8, ls=":",
                    label="ISO 6336-1 (c_gammabeta of method B, F_t/b)")
    for name, g in geo.line_of_action.as_dict().items():
        low.axvline(g, color="0.6", lw=0.6)
        low.text(g, 1.0, name, transform=low.get_xaxis_transform(), ha="center",
                 va="bottom", fontsize=8)
    low.set_xlabel("g of the reference tooth / mm")
    low.set_ylabel("K_Hbeta")
    low.legend(fontsize=7)
    return _save(fig, out_dir / "face.png")


def plot_flank_maps(out_dir: Path, g_mm: np.ndarray, z_mm: np.ndarray,
                    maps: list[tuple[str, str, np.ndarray]], title: str) -> Path:
    """face_maps.png: maps over the pinion flank, the path's g (the profile) against z
    across the face, one panel per (label, unit, (g, z) array)."""
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 4.2), squeeze=False)
    for ax, (label, unit, values) in zip(axes[0], maps, strict=True):
        top = float(np.percentile(values, 98.0))  # a tip corner's spike above the scale
        mesh = ax.pcolormesh(z_mm, g_mm, values, shading="nearest", cmap="viridis",
                             vmax=top if top > 0.0 else None)
        fig.colorbar(mesh, ax=ax, label=f"{label} / {unit}", extend="max")
        ax.set_xlabel("z across the face / mm")
        ax.set_ylabel("g on the path (pinion profile) / mm")
        ax.set_title(label, fontsize=9)
    fig.suptitle(title, fontsize=10)
    return _save(fig, Path(out_dir) / "face_maps.png")


def plot_face_life(out_dir: Path, run_in, limit_mm: float, title: str) -> Path:
    """face_life.png: K_Hbeta against load cycles as the wear evens the face, and the
    largest wear on the path by the mean load and over the face's sections."""
    out_dir = Path(out_dir)
    fig, (top, low) = plt.subplots(2, 1, figsize=(8, 7.5), sharex=True)
    starts = np.concatenate([[0.0], run_in.cycles[:-1]])
    top.plot(starts, run_in.face_load_factor, "o-", ms=3, label="largest over the pass")
    top.plot(starts, run_in.face_load_factor_mean, "s--", ms=3,
             label="mean over the pass's positions")
    top.axhline(1.0, color="0.5", lw=0.6)
    top.legend(fontsize=7)
    top.set_ylabel("K_Hbeta at the update's start")
    top.set_title(title, fontsize=10)
    low.plot(run_in.cycles, run_in.max_wear_mean_load_mm, "-", label="largest, mean load")
    low.plot(run_in.cycles, run_in.max_wear_face_mm, "--", label="largest over the face")
    low.plot(run_in.cycles, run_in.mean_wear_mean_load_mm, "-", lw=0.8,
             label="mean along the path, mean load")
    low.plot(run_in.cycles, run_in.mean_wear_worst_section_mm, "--", lw=0.8,
             label="mean along the path, most worn section")
    low.axhline(limit_mm, color="k", lw=0.6, ls=":", label="limit")
    low.set_xlabel("load cycles")
    low.set_ylabel("wear at the contact of the path / mm")
    low.legend(fontsize=7)
    return _save(fig, out_dir / "face_life.png")


def _life_stages(out_dir: Path, n_updates: int, skip: Sequence[str] = (),
                 count: int = 4) -> list[int]:
    """About ``count`` cycles spread over the run (the last always), whose profiles exist
    and are not in ``skip`` (found damaged)."""
    picks = sorted({max(1, round(n_updates * (k + 1) / count)) for k in range(count)})
    return [c for c in picks if (out_dir / "cycles" / f"wear_{c:03d}.csv").is_file()
            and f"cycles/wear_{c:03d}.csv" not in skip]

def _is_number(value) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_)


SWEEP_WEAR = (("max_wear_mm", "o-", "FE max"), ("mean_wear_mm", "s--", "FE flank mean"),
              ("vdi_max_wear_mm", "^:", "VDI 2736 max"))
SWEEP_LIFE = (("life_cycles_fe_max", "o-", "FE max"), ("life_cycles_fe_mean", "s--",
                                                      "FE flank mean"),
              ("life_cycles_vdi_max", "^:", "VDI 2736 max"),
              ("life_cycles_vdi_mean", "v-.", "VDI 2736 mean"))


def plot_sweep(table, keys: tuple[str, ...], out_dir: str | Path) -> list[Path]:
    """A sweep's wear against each varied key, one PNG per key: a line per cycle
    increment and combination of the other keys' values. A life sweep shows its lives
    instead (the wear at its end is the limit, not a result), points stopped by their cap
    with the lives they reached, and each FE life's GCI as its error bar where the
    convergence study ran."""
    out_dir = Path(out_dir)
    done = table[table["status"] != "failed"]  # with life points stopped by their cap
    if done.empty:
        return []
    life = "life_cycles_fe_max" in done
    columns = SWEEP_LIFE if life else SWEEP_WEAR
    written = []
    for key in keys:
        values = list(dict.fromkeys(table[key]))
        numeric = all(_is_number(v) for v in values)
        fig, ax = plt.subplots(figsize=(8, 4.8))
        others = [k for k in keys if k != key]
        for n, (label, group) in enumerate(done.groupby(["dN", *others], sort=False)):
            label = label if isinstance(label, tuple) else (label,)
            name = ", ".join([f"dN = {label[0]}", *(f"{k.split('.')[-1]} = {v}" for k, v in
                                                    zip(others, label[1:], strict=True))])
            group = group.assign(_x=[v if numeric else values.index(v) for v in group[key]]
                                 ).sort_values("_x")
            for i, (col, style, _) in enumerate(columns):
                y = group[col].astype(float) * (1.0 if life else 1e3)
                ax.plot(group["_x"], y, style, color=f"C{n % 10}", label=name if i == 0 else None)
                gci = col.replace("life_cycles_", "gci_")  # the GCI band of a converged life
                if gci in group:
                    ax.errorbar(group["_x"], y, yerr=group[gci].astype(float) * y, fmt="none",
                                ecolor=f"C{n % 10}", capsize=3)
        ax.set_ylabel("load cycles to the wear limit" if life else "wear depth / um")
        ax.set_title("life of the pinion" if life else "wear of the pinion flank")
        if life:
            ax.set_yscale("log")
        ax.set_xlabel(key)
        if not numeric:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
        handles, labels = ax.get_legend_handles_labels()
        handles, labels = handles[:10], labels[:10]  # the first ten lines; then styles
        for _, style, text in columns:
            handles += ax.plot([], [], style, color="0.3")
            labels.append(text)
        ax.legend(handles, labels, fontsize=7)
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in key)
        written.append(_save(fig, out_dir / f"sweep_{safe}.png"))
    return written


def plot_convergence(block: dict, path: Path, title: str) -> Path:
    """Each life criterion against the element size on the flank (log axis): the three
    meshes, Richardson's extrapolated life at h = 0 drawn at a tenth of the finest h, and
    the case's life with its GCI band and the halved step's life."""
    fig, ax = plt.subplots(figsize=(8, 4.8))
    sizes = [r["contact_size_mm"] for r in block["runs"] if r["name"] != "step / 2"]
    for n, c in enumerate(block["criteria"]):
        grid, color = c["grid"], f"C{n % 10}"
        values = [np.nan if v is None else v for v in grid["values"]]
        ax.plot(sizes, values, "o-", color=color, label=f"{c['criterion']} ({grid['kind']})")
        if grid["gci"] is not None and np.isfinite(values[0]):
            ax.errorbar([sizes[0]], [values[0]], yerr=[grid["gci"] * values[0]], color=color,
                        capsize=4)
        if grid["extrapolated"] is not None:
            ax.plot([sizes[0] / 10.0], [grid["extrapolated"]], "*", color=color, ms=10)
        if c["halved_step_life"] is not None:
            ax.plot([sizes[0]], [c["halved_step_life"]], "x", color=color, ms=9)
    ax.set_xscale("log")
    ax.set_xlabel("element size on the flank / mm (log)")
    ax.set_ylabel("load cycles to the wear limit")
    ax.set_title(title)
    ax.plot([], [], "*", color="0.3", label="extrapolated (drawn at h/10)")
    ax.plot([], [], "x", color="0.3", label="step halved")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_fit(levels: list[dict], loa: dict[str, float], path: Path, title: str) -> Path:
    """Measured wear against the fitted run's, one panel per load level: the profile
    along the line of action, or the mean as two bars."""
    fig, axes = _panels(len(levels))
    for ax, level in zip(axes, levels, strict=True):
        label = f"{level['torque_Nm']:g} N m, {level['cycles']:,} cycles"
        if level["kind"] == "profile":
            ax.plot(level["profile_g_mm"], np.asarray(level["profile_wear_mm"]) * 1e3,
                    "-", color="tab:blue", label="fitted run")
            ax.plot(level["g_mm"], np.asarray(level["measured_mm"]) * 1e3, "o", ms=3,
                    color="black", label="measured")
            for name, g in loa.items():
                ax.axvline(g, color="0.8", lw=0.8)
                ax.text(g, ax.get_ylim()[1], name, ha="center", va="bottom", fontsize=7)
            ax.set_xlabel("g on the line of action (mm)")
            ax.legend(fontsize=8)
        else:
            ax.bar([0, 1], [level["measured_mm"][0] * 1e3, level["fitted_mm"][0] * 1e3],
                   color=["black", "tab:blue"], tick_label=["measured", "fitted run"])
        ax.set_ylabel("flank wear (um)")
        ax.set_title(label, fontsize=9)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)
