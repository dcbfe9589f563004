"""Figures of docs/validation.md (matplotlib, PNG): step test, kinematic curves, road excerpt."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def step_figure(path: Path, t: np.ndarray, zr: np.ndarray, curves: dict[str, np.ndarray]) -> None:
    """Sprung-mass acceleration [m/s^2] of the step test per model (the paper's Fig. 3 analogue), post above."""
    plt = _plt()
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, gridspec_kw={"height_ratios": [1, 3]})
    a0.plot(t, zr * 1e3, "k")
    a0.set_ylabel("post FL [mm]")
    for (name, y), style in zip(curves.items(), ("-", "--", ":", "-."), strict=False):
        a1.plot(t, y, style, label=name, lw=1.4)  # styles: the 2-DOF and the quarter car nearly coincide
    a1.set_xlabel("t [s]")
    a1.set_ylabel("sprung-mass acceleration [m/s$^2$]")
    a1.legend()
    a1.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def kinematics_figure(path: Path, kin: dict) -> None:
    """Camber, caster, kingpin [deg] and strut length change [mm] against wheel travel [mm], both models."""
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
    tw, two = kin["twin"], kin["two_dof"]
    for ax, key, unit, scale in zip(axes, ("camber", "caster", "kingpin", "strut"), ("deg", "deg", "deg", "mm"),
                                    (180 / math.pi, 180 / math.pi, 180 / math.pi, 1e3), strict=True):
        ax.plot(two["travel"] * 1e3, two[key] * scale, label="2-DOF (kinematics.py)")
        ax.plot(tw["travel"] * 1e3, tw[key] * scale, "--", label="Macpherson twin")
        ax.set_xlabel("wheel travel (q rise) [mm]")
        ax.set_title(f"{key} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def road_figure(path: Path, t: np.ndarray, window: tuple[float, float], curves: dict[str, dict]) -> None:
    """An excerpt of the class C road run: acc_zs [m/s^2] and d [mm] per model."""
    plt = _plt()
    w = (t >= window[0]) & (t <= window[1])
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for name, out in curves.items():
        a0.plot(t[w], out["zs_ddot"][w], lw=1, label=name)
        a1.plot(t[w], out["d"][w] * 1e3, lw=1, label=name)
    a0.set_ylabel("acc_zs [m/s$^2$]")
    a1.set_ylabel("d = zs - zu [mm]")
    a1.set_xlabel("t [s]")
    a0.legend(fontsize=8)
    for a in (a0, a1):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
