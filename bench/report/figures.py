"""The report's figures (matplotlib, Agg backend): the paper's Figs. 4-7 for one run, every enforcer side by
side, compute-time distributions and a sweep's metrics against the swept parameter.

Each ``figure_*`` function returns a matplotlib figure; :func:`save` writes it (PNG, :data:`FIG_DPI`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from bench.report.tables import SWEEP_METRICS
from plant.state import LEG_NAMES

FIG_DPI = 110
"""Resolution of the written figures [dots per inch]."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _contact_mask(log: pd.DataFrame, leg: str) -> np.ndarray:
    return log[f"grf_{leg}_z"].to_numpy() > 1e-9


def _time_figure(log: pd.DataFrame, nrows: int, ncols: int, size_in: tuple[float, float]):
    """``(t, fig, axes)``: the log's time column [s] and a grid of panels sharing the time axis (size in inches),
    with the log's events marked on every panel (:func:`mark_events`)."""
    fig, axes = _pyplot().subplots(nrows, ncols, figsize=size_in, sharex=True)
    for ax in np.ravel(axes):
        mark_events(ax, log)
    return log["time_s"].to_numpy(), fig, axes


def _segments(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The time intervals ``[t_start, t_end)`` where ``mask`` holds (contiguous rows) [s]."""
    if not mask.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(edges[::2], edges[1::2])]


def mark_events(ax, log: pd.DataFrame) -> None:
    """Mark the log's disturbances on a time axis: pushes shaded (orange) while they act, the start of every
    event (the ``event`` column taking a new value) a dotted line, and the time a stance foot stands on a
    friction patch shaded (blue). Logs without these columns (made before them) are left unmarked."""
    if "event" not in log or not len(log):
        return
    t = log["time_s"].to_numpy()
    push = np.abs(log[["push_x_N", "push_y_N", "push_z_N"]].to_numpy()).sum(axis=1) > 0.0
    for a, b in _segments(t, push):
        ax.axvspan(a, b, color="C1", alpha=0.2, lw=0)
    on_patch = (log["patch_1"].to_numpy() >= 0) | (log["patch_2"].to_numpy() >= 0)
    for a, b in _segments(t, on_patch):
        ax.axvspan(a, b, color="C0", alpha=0.08, lw=0)
    event = log["event"].to_numpy()
    starts = np.flatnonzero((event >= 0) & (np.diff(np.concatenate([[-1], event])) != 0))
    for row in starts:
        if row == 0 or event[row] != event[row - 1]:
            ax.axvline(t[row], color="0.4", ls=":", lw=1.0)


def _finish(fig, title: str):
    """Title the figure, lay it out and return it."""
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def save(fig, path: Path, *, crop: bool = False) -> None:
    """Write ``fig`` to ``path`` (PNG) and close it.

    ``crop``: cut the canvas to what is drawn (``bbox_inches="tight"``), for a figure with artists outside its
    axes that :meth:`~matplotlib.figure.Figure.tight_layout` does not place (the pyramid's legends below the
    axes). Off for the others, which ``tight_layout`` has laid out already: cropping lays a figure out a second
    time, a quarter of a report's drawing time."""
    fig.savefig(path, dpi=FIG_DPI, bbox_inches="tight" if crop else None)
    _pyplot().close(fig)


def figure_states(log: pd.DataFrame, title: str):
    """Paper Fig. 4: body position, velocity (target dashed) and attitude against time."""
    t, fig, axes = _time_figure(log, 3, 3, (11, 7))
    for j, ax_name in enumerate("xyz"):
        ax = axes[0, j]
        ax.plot(t, log[f"p_{ax_name}"], label="plant")
        ax.plot(t, log[f"xr_p{ax_name}"], "--", label="target $x_r$")
        ax.set_ylabel(f"$p_{ax_name}$ [m]")
        ax = axes[1, j]
        ax.plot(t, log[f"v_{ax_name}"], label="plant")
        ax.plot(t, log[f"xr_v{ax_name}"], "--", label="target $x_r$")
        ax.set_ylabel(f"$v_{ax_name}$ [m/s]")
    for j, (col, name) in enumerate((("roll_rad", "roll"), ("pitch_rad", "pitch"), ("yaw_rad", "yaw"))):
        ax = axes[2, j]
        ax.plot(t, np.degrees(log[col].to_numpy()))
        ax.set_ylabel(f"{name} [deg]")
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    return _finish(fig, title)


def figure_grf(log: pd.DataFrame, mu_s: float, title: str):
    """Paper Fig. 5: tangential stance GRF of every foot with the friction-pyramid bounds ``+-mu_s u_z`` dashed."""
    t, fig, axes = _time_figure(log, len(LEG_NAMES), 2, (11, 8))
    for i, leg in enumerate(LEG_NAMES):
        contact = _contact_mask(log, leg)
        bound = np.where(contact, mu_s * log[f"grf_{leg}_z"].to_numpy(), np.nan)
        for j, comp in enumerate("xy"):
            ax = axes[i, j]
            u = np.where(contact, log[f"grf_{leg}_{comp}"].to_numpy(), np.nan)
            ax.plot(t, u, lw=1.0, label=f"$u_{comp}$ (plant)")
            ax.plot(t, bound, "k--", lw=0.8, label=r"$\pm\mu_s u_z$")
            ax.plot(t, -bound, "k--", lw=0.8)
            ax.set_ylabel(f"{leg} $u_{comp}$ [N]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    return _finish(fig, title)


def figure_constraints(log: pd.DataFrame, title: str):
    """Paper Fig. 6: TIP model constraint values at the target (``h_r``) and at the command (``h_w``)."""
    t, fig, axes = _time_figure(log, 2, 1, (11, 6))
    ax = axes[0]
    ax.plot(t, log["h_r_min"], lw=1.0, label=r"$\min_k h_{r,k}$ (target)")
    ax.plot(t, log["h_w_min"], lw=1.0, label=r"$\min_k h_{w,k}$ (applied)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("min over rows [N]")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1]
    for k in range(10):
        ax.plot(t, log[f"h_w_{k}"], lw=0.6, label=f"$h_{{w,{k}}}$")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("$h_w$ per row [N]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=6, ncol=5)
    for a in axes:
        a.grid(alpha=0.3)
    return _finish(fig, title)


def figure_reference(log: pd.DataFrame, title: str):
    """Paper Fig. 7: target reference ``x_r`` against the applied reference ``x_w``."""
    t, fig, axes = _time_figure(log, 2, 3, (11, 5.5))
    labels = {"px": "$p_x$ [m]", "py": "$p_y$ [m]", "pz": "$p_z$ [m]",
              "vx": "$v_x$ [m/s]", "vy": "$v_y$ [m/s]", "vz": "$v_z$ [m/s]"}
    for k, comp in enumerate(("px", "py", "pz", "vx", "vy", "vz")):
        ax = axes[k // 3, k % 3]
        ax.plot(t, log[f"xr_{comp}"], "--", label="target $x_r$")
        ax.plot(t, log[f"xw_{comp}"], lw=1.0, label="applied $x_w$")
        ax.set_ylabel(labels[comp])
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    return _finish(fig, title)


def figure_compare(logs: Mapping[str, pd.DataFrame], mu_s: float, title: str):
    """The GRF/constraint view of every enforcer side by side (one column each).

    Rows: actual friction ratio of the stance feet (``mu_s`` dashed; the true coefficient under the feet,
    dotted, where friction patches change it), the model constraint (``min h_w``, ``min h_r`` faint) and the
    actual violation. Events marked (:func:`mark_events`).
    """
    plt = _pyplot()
    names = list(logs)
    fig, axes = plt.subplots(3, len(names), figsize=(3.3 * len(names) + 1, 7.5), sharex=True, sharey="row",
                             squeeze=False)
    for j, name in enumerate(names):
        log = logs[name]
        for ax in axes[:, j]:
            mark_events(ax, log)
        t = log["time_s"].to_numpy()
        ratio = np.fmax(log["friction_ratio_1"].to_numpy(), log["friction_ratio_2"].to_numpy())
        ax = axes[0, j]
        ax.plot(t, ratio, lw=0.8)
        ax.axhline(mu_s, color="k", ls="--", lw=0.8, label=r"$\mu_s$")
        if "mu_true_1" in log and np.nanmin(log[["mu_true_1", "mu_true_2"]].to_numpy(), initial=mu_s) < mu_s:
            under = np.fmin(log["mu_true_1"].to_numpy(), log["mu_true_2"].to_numpy())
            ax.plot(t, under, "k:", lw=0.8, label=r"$\mu_s$ under the feet")
        ax.set_ylim(0.0, max(3.0 * mu_s, 1e-3))
        ax.set_title(name)
        ax = axes[1, j]
        ax.plot(t, log["h_r_min"], lw=0.6, alpha=0.5, label=r"$\min h_r$")
        ax.plot(t, log["h_w_min"], lw=0.9, label=r"$\min h_w$")
        ax.axhline(0.0, color="k", lw=0.8)
        ax = axes[2, j]
        ax.plot(t, np.fmax(log["violation_1_N"].to_numpy(), log["violation_2_N"].to_numpy()), lw=0.8, color="C3")
        ax.set_xlabel("time [s]")
    axes[0, 0].set_ylabel("actual friction ratio [-]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[1, 0].set_ylabel("model constraint [N]")
    axes[1, 0].legend(loc="lower right", fontsize=8)
    axes[2, 0].set_ylabel("actual violation [N]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    return _finish(fig, title)


def leaves_the_line(log: pd.DataFrame) -> bool:
    """Whether the run's reference leaves the straight line along x (a path that steers: the top view is drawn)."""
    lateral = log["xr_py"].to_numpy()
    return bool(len(lateral) and np.nanmax(lateral) - np.nanmin(lateral) > 1e-9)


def figure_top_view(logs: Mapping[str, pd.DataFrame], title: str):
    """The path from above, every enforcer (one panel each): the reference position (dashed), the body's CoM (a
    cross where it fell, at the log's last row) and the stance feet at the start of every step (dots)."""
    plt = _pyplot()
    names = list(logs)
    fig, axes = plt.subplots(1, len(names), figsize=(3.3 * len(names) + 1, 3.8), sharex=True, sharey=True,
                             squeeze=False)
    for ax, name in zip(axes[0], names):
        log = logs[name]
        walk = log[log["stance_pair"] >= 0]
        ax.plot(log["xr_px"], log["xr_py"], "k--", lw=0.9, label="reference")
        ax.plot(log["p_x"], log["p_y"], lw=1.0, color="C0", label="CoM")
        starts = walk[np.diff(np.concatenate([[-1], walk["stance_pair"].to_numpy()])) != 0]
        for leg in LEG_NAMES:
            ax.plot(starts[f"foot_{leg}_x"], starts[f"foot_{leg}_y"], ".", ms=2, color="0.55")
        ax.plot(log["p_x"].iloc[-1], log["p_y"].iloc[-1], "x", color="C3", ms=7)
        ax.set_title(name)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("y [m]")
    axes[0, 0].legend(loc="best", fontsize=8)
    return _finish(fig, title)


def figure_compute_times(replay_samples: pd.DataFrame | None, logs: Mapping[str, pd.DataFrame], title: str):
    """Distributions of per-call compute time on a log axis: replayed (fair) and in-loop."""
    plt = _pyplot()
    panels = []
    if replay_samples is not None and len(replay_samples):
        panels.append(("replayed observations (fair timing)",
                       {n: g["call_ns"].to_numpy() for n, g in replay_samples.groupby("enforcer", sort=False)}))
    if logs or not panels:
        panels.append(("in the closed loop", {n: log["compute_ns"].to_numpy() for n, log in logs.items()}))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False, sharex=True)
    all_us = np.concatenate([np.asarray(v, float) / 1e3 for _, d in panels for v in d.values() if len(v)]
                            or [np.array([1.0])])
    all_us = all_us[all_us > 0]
    lo, hi = (max(all_us.min(), 1e-2), all_us.max()) if all_us.size else (0.1, 10.0)
    bins = np.logspace(np.log10(lo) - 0.05, np.log10(max(hi, lo * 10)) + 0.05, 80)
    for ax, (name, data) in zip(axes[0], panels):
        for label, ns in data.items():
            us = np.asarray(ns, float) / 1e3
            us = us[us > 0]
            if us.size:
                ax.hist(us, bins=bins, histtype="step", weights=np.full(us.size, 1.0 / us.size), lw=1.2,
                        label=f"{label} (median {np.median(us):.3g} us)")
        ax.set_xscale("log")
        ax.set_xlabel("time per enforcer call [us]")
        ax.set_ylabel("fraction of calls per bin")
        ax.set_title(name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    return _finish(fig, title)


def figure_sweep(sweep: pd.DataFrame, parameter: str, title: str):
    """Violation / fall / speed error against the swept ``parameter``, one line per enforcer."""
    plt = _pyplot()
    ncols = 4
    nrows = -(-len(SWEEP_METRICS) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.2 * nrows), squeeze=False)
    for ax in axes.ravel()[len(SWEEP_METRICS):]:
        ax.set_visible(False)
    for ax, (metric, label) in zip(axes.ravel(), SWEEP_METRICS.items()):
        for name, group in sweep.groupby("enforcer", sort=False):
            g = group.sort_values(parameter)
            y = pd.to_numeric(g[metric].astype("object").where(g[metric].notna(), np.nan),
                              errors="coerce").astype(float)
            ax.plot(g[parameter].to_numpy(float), y.to_numpy(), "o-", ms=3, label=str(name))
        if metric == "fell":
            ax.set_ylim(-0.05, 1.05)
            ax.set_yticks([0, 1], ["no", "yes"])
        ax.set_xlabel(parameter)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    return _finish(fig, title)

