"""Figures of the early-warning evaluation (``bench/early_warning.py``), on :mod:`.canvas`.

They take the bench's plain results (dicts of operating points), not its arrays, so that a
figure can be redrawn from ``bench/results/early_warning.json`` alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from .canvas import new_figure, save_figure

__all__ = ["MONITOR_STYLE", "plot_operating_points"]

MONITOR_STYLE: dict[str, dict[str, Any]] = {
    "vehstab_predictive": {"color": "tab:blue", "marker": "o", "label": "vehstab predictive"},
    "vehstab_static": {"color": "tab:cyan", "marker": ".", "label": "vehstab static (on-delay)"},
    "envelope": {"color": "tab:red", "marker": "s", "label": "production envelope"},
    "stanford_envelope": {"color": "tab:orange", "marker": "^", "label": "Stanford envelope"},
}
"""Colour, marker and legend label per monitor name."""


def _panel(ax, title: str, curves: Mapping[str, Sequence[Mapping]], rates: Sequence[float]
           ) -> None:
    for name, pts in curves.items():
        st = MONITOR_STYLE.get(name, {"label": name})
        xy = sorted((p["false_alarms_per_hour"], p["median_lead_time_s"]) for p in pts
                    if p["median_lead_time_s"] is not None)
        if not xy:
            continue
        x = [max(a, 0.05) for a, _ in xy]  # zero false alarms drawn at the axis' floor
        ax.plot(x, [b for _, b in xy], marker=st.get("marker"), color=st.get("color"),
                label=st["label"], lw=1.2, ms=3.5)
    for r in rates:
        ax.axvline(r, color="0.6", lw=0.8, ls=":")
    ax.axhline(1.5, color="0.4", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xlabel("false alarms per hour of benign driving (0 drawn at 0.05)")
    ax.set_ylabel("median lead time to loss of control [s]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def plot_operating_points(suites: Mapping[str, Mapping[str, Sequence[Mapping]]],
                          rates: Sequence[float] = (1.0, 3.0, 10.0),
                          path: str | Path | None = None) -> Any:
    """Lead time against false-alarm rate, one panel per suite, one curve per monitor.

    ``suites``: suite title -> monitor name -> operating points (each a mapping with
    ``false_alarms_per_hour`` [1/h] and ``median_lead_time_s`` [s] or None). Dotted verticals
    at ``rates``; dashed horizontal at the 1.5 s goal. Written to ``path`` if given.
    """
    fig = new_figure((5.2 * max(len(suites), 1), 4.2))
    axes = fig.subplots(1, max(len(suites), 1), squeeze=False)[0]
    for ax, (title, curves) in zip(axes, suites.items()):
        _panel(ax, title, curves, rates)
    save_figure(fig, path)
    return fig
