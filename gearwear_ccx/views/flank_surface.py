"""The pinion flank across the face as a surface for ParaView (face_flank.vtu): the
face's maps (profile against face) on the flank itself.

A point of the map at (g, z) is the flank point of the pinion's reference tooth that
meets the mate at g, at z across the face, turned about the pinion's axis by the helix
(z tan(beta) / r, as engines/helical.py places its sections); the cells are the map's
quads, and every map is a point field on them (units in the field's name).
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from ..wear.scene import rotate_about


def flank_points(flank_xy: np.ndarray, flank_g_mm: np.ndarray, g_mm: np.ndarray,
                 z_mm: np.ndarray, turn_per_mm: float) -> np.ndarray:
    """(len(g) * len(z), 3) the flank's points, g fastest: the flank polyline (its
    nodes' g) interpolated at each g, each row of z turned by z * turn_per_mm about the
    pinion's axis (its frame's origin)."""
    order = np.argsort(flank_g_mm)
    x = np.interp(g_mm, flank_g_mm[order], flank_xy[order, 0])
    y = np.interp(g_mm, flank_g_mm[order], flank_xy[order, 1])
    xy = np.column_stack([x, y])
    return np.vstack([np.column_stack([rotate_about(xy, z * turn_per_mm, (0.0, 0.0)),
                                       np.full(len(g_mm), z)]) for z in z_mm])


def write_flank_surface(path: Path, points_xyz: np.ndarray, n_g: int, n_z: int,
                        fields: dict[str, np.ndarray]) -> Path:
    """face_flank.vtu: quads over the (g, z) grid; ``fields`` (n_g, n_z) each."""
    i, j = np.meshgrid(np.arange(n_g - 1), np.arange(n_z - 1), indexing="ij")
    first = (j * n_g + i).ravel()
    quads = np.column_stack([first, first + 1, first + n_g + 1, first + n_g])
    data = {name: np.asarray(v, dtype=float).T.ravel() for name, v in fields.items()}
    meshio.Mesh(points_xyz, [("quad", quads)], point_data=data).write(path)
    return Path(path)


__all__ = ["flank_points", "write_flank_surface"]
