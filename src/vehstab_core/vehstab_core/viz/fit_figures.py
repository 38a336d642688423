"""Figures of the fit report: force vs slip per axle (data cloud and fitted curve), residuals over
time, and estimated vs measured sideslip. Built on :mod:`.canvas` (matplotlib ``Figure`` on the Agg
canvas, no global backend switch)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.single_track import tyre_force
from ..estimation.combined import combined_slip_factor
from ..estimation.identify import Identification
from .canvas import new_figure

__all__ = ["plot_fit", "plot_sideslip"]


def plot_fit(idn: Identification, directory: str | Path) -> list[Path]:
    """Write ``axle_fit.png`` and ``residuals.png`` to ``directory``; returns the paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    s = idn.samples
    axles = [("front", s.alpha_front, s.force_front, idn.front),
             ("rear", s.alpha_rear, s.force_rear, idn.rear)]
    fig = new_figure((11, 4.5))
    for i, (name, a, f, fit) in enumerate(axles):
        ax = fig.add_subplot(1, 2, i + 1)
        ax.scatter(a, f, s=1, alpha=0.3, color="0.5", label="data (rigid-body forces)")
        grid = np.linspace(-1.3 * np.abs(a).max(), 1.3 * np.abs(a).max(), 300)
        ax.plot(grid, tyre_force(fit.tyre, grid), "C3", lw=2,
                label=f"fit ({fit.mode.value}) at a_x = 0: B={fit.tyre.b:.3g} "
                      f"C={fit.tyre.c:.3g} D={fit.tyre.d:.4g} E={fit.tyre.e:.3g}, "
                      f"c={fit.combined_slip:.3g} s^2/m")
        ax.axvspan(-fit.slip_abs_p995, fit.slip_abs_p995, color="C0", alpha=0.07)
        ax.set_xlabel(f"{name} slip angle [rad]")
        ax.set_ylabel("lateral axle force [N]")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    p1 = out / "axle_fit.png"
    fig.savefig(p1, dpi=110, bbox_inches="tight")
    fig = new_figure((11, 4))
    ax = fig.add_subplot(1, 1, 1)
    for name, a, f, fit in axles:
        model = tyre_force(fit.tyre, a)
        if s.longitudinal_acceleration is not None and fit.combined_slip > 0.0:
            model = combined_slip_factor(fit.combined_slip, s.longitudinal_acceleration) * model
        ax.plot(s.t, model - f, ".", ms=1, label=f"{name}: RMS {fit.rms_residual:.0f} N")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force residual (fit - data) [N]")
    ax.legend(markerscale=8)
    ax.grid(True, alpha=0.3)
    p2 = out / "residuals.png"
    fig.savefig(p2, dpi=110, bbox_inches="tight")
    return [p1, p2]


def plot_sideslip(t, measured, estimated, stddev, baseline, path: str | Path, title: str) -> Path:
    """Estimated (with its 2-sigma band), measured and baseline sideslip over time [rad]."""
    fig = new_figure((12, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    ax.fill_between(t, estimated - 2 * stddev, estimated + 2 * stddev, color="C0", alpha=0.2,
                    lw=0, label="estimate +- 2 sigma")
    ax.plot(t, measured, "k", lw=1.2, label="measured (INS)")
    ax.plot(t, estimated, "C0", lw=1, label="EKF (identified tyres)")
    ax.plot(t, baseline, "C3", lw=0.8, alpha=0.8, label="baseline (linear KF)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("sideslip angle [rad]")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=4, loc="lower left")
    ax.grid(True, alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path
