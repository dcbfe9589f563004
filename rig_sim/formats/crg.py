"""ASAM OpenCRG road surfaces (``.crg``, all four data formats KRBI, KDBI, LRFI, LDFI) on ``pyopencrg``: read.

A CRG road is an elevation grid z(u, v) [m] over the distance u along its reference line and the lateral
position v (+ left). What a rig needs of it is the elevation along the wheel paths: ``long_sections`` gives it
relative to the reference line (its slope and banking are the vehicle's attitude on the road, not a post
motion). Cells without data (NaN) on a wheel path are refused: a rig cannot drive a hole in the data.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats.base import FormatWarning


def long_sections(path: str | os.PathLike, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u (m,) [m] from 0, z (k, m) [m]): the road's elevation relative to its reference line at the lateral
    positions ``v`` (k,) [m], at every cross section of the file (spacing ``u_inc``)."""
    import pyopencrg

    p = Path(path)
    if not p.is_file():
        raise ParameterError("road_file", str(path), "an existing OpenCRG file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            road = pyopencrg.read(str(p))
    except Exception as exc:  # pyopencrg raises CrgCheckError, ValueError, OSError... on bad files
        text = " ".join(str(exc).split())[:200]
        raise ParameterError("road_file", f"{p}: {type(exc).__name__}: {text}", "a valid OpenCRG file") from None
    for w in caught:
        warnings.warn(FormatWarning(f"{p}: {' '.join(str(w.message).split())}"), stacklevel=2)
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    grid_v = np.asarray(road.v, dtype=np.float64)
    if np.any(v < grid_v[0]) or np.any(v > grid_v[-1]):
        raise ParameterError("road_file", f"{p}: wheel paths at v = {v.tolist()} m",
                             f"inside the road's width {grid_v[0]}..{grid_v[-1]} m")
    u = np.asarray(road.u, dtype=np.float64)
    z = np.vstack([_long_section(np.asarray(road.z, dtype=np.float64), grid_v, vk) for vk in v])
    bad = ~np.isfinite(z)
    if bad.any():
        k, i = (int(a) for a in np.argwhere(bad)[0])
        raise ParameterError("road_file", f"{p}: {int(bad.sum())} NaN cells on the wheel paths (first at "
                             f"u = {u[i]:.6g} m, v = {v[k]:.6g} m)", "elevation data on every wheel path")
    return u - u[0], z


def _long_section(grid: np.ndarray, grid_v: np.ndarray, v: float) -> np.ndarray:
    """Elevation (nu,) at lateral position ``v``: linear between the two long sections around it (exactly the
    stored section when ``v`` is one; a NaN in either neighbour stays NaN)."""
    j = int(np.clip(np.searchsorted(grid_v, v, side="right") - 1, 0, grid_v.size - 2))
    f = (v - grid_v[j]) / (grid_v[j + 1] - grid_v[j])
    if f == 0.0:
        return grid[:, j].copy()
    if f == 1.0:
        return grid[:, j + 1].copy()
    return (1.0 - f) * grid[:, j] + f * grid[:, j + 1]
