"""The friction-pyramid figure: every loaded stance GRF of a run inside the cross-section of its pyramid.

The four-face friction pyramid of a foot, ``|u_x| <= mu u_z`` and ``|u_y| <= mu u_z`` (the paper's eq. 13,
tangential components in the surface frame), is the unit square in the coordinates
``(u_x / (mu u_z), u_y / (mu u_z))`` whatever the normal force. :func:`run_points` puts each loaded
stance-foot sample of a log there (stance feet carrying ``u_z >= u_min``; the ``u_min`` face is not part of
the cross-section, so samples below it are counted, not drawn), and :func:`figure_pyramid` draws one panel
per enforcer: the plant's actual GRF against the true friction under the foot, and the enforcer's predicted
GRF against the friction it believes, with every point outside the square marked and counted.

The predicted GRF is the enforcer's (``grf_pred_*`` columns); an enforcer that predicts none (``none``)
gets the TIP model's force at its command instead, recovered from the logged constraint rows ``h_w``
(``u_z = h_4 + u_min``, ``u_x = (h_1 - h_0) / 2``, ``u_y = (h_3 - h_2) / 2`` per foot, governors.tip).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

from bench.analysis.metrics import ACTUAL_VIOLATION_TOL_N, MODEL_VIOLATION_TOL_N, stance_legs
from bench.report.figures import _finish, _pyplot
from bench.report.scene import Scene
from plant.state import LEG_NAMES

#: File name of the figure in a report's ``figures/``.
FIGURE_NAME = "pyramid.png"

#: Sources of the points of one panel.
ACTUAL, PREDICTED, TIP_AT_COMMAND = "actual", "predicted", "TIP model at the command"


@dataclass(frozen=True)
class PyramidPoints:
    """Stance-foot GRF samples of one run in the cross-section of their friction pyramid.

    Attributes
    ----------
    source : str
        :data:`ACTUAL`, :data:`PREDICTED` or :data:`TIP_AT_COMMAND`.
    x, y : ndarray (n,)
        Tangential components over ``mu u_z``, surface frame [-], of the loaded samples.
    leg : ndarray (n,) of int
        Leg index (FR, FL, HR, HL = 0..3) of each sample.
    outside : ndarray (n,) of bool
        The sample leaves the pyramid: ``max(|u_x|, |u_y|) - mu u_z`` above the tolerance [N].
    below_u_min : int
        Stance samples with ``u_z < u_min`` (not placed in the cross-section).
    """

    source: str
    x: np.ndarray
    y: np.ndarray
    leg: np.ndarray
    outside: np.ndarray
    below_u_min: int

    @property
    def n(self) -> int:
        """Loaded samples placed in the cross-section."""
        return int(self.x.size)

    @property
    def n_outside(self) -> int:
        """Samples outside the pyramid."""
        return int(np.count_nonzero(self.outside))


def _points(source: str, u_world: np.ndarray, legs: np.ndarray, mu: np.ndarray, scene: Scene, tol_N: float,
            surface_frame: bool = False) -> PyramidPoints:
    """Samples ``u_world`` (n, 3) [N] of legs ``legs`` (n,) against friction ``mu`` (n,) [-]."""
    finite = np.all(np.isfinite(u_world), axis=1) & np.isfinite(mu)
    u = u_world[finite] if surface_frame else u_world[finite] @ scene.surface_rotation().T
    legs, mu = legs[finite], mu[finite]
    loaded = u[:, 2] >= scene.u_min_N
    u, legs, mu = u[loaded], legs[loaded], mu[loaded]
    bound = mu * u[:, 2]
    outside = np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1])) - bound > tol_N
    return PyramidPoints(source, u[:, 0] / bound, u[:, 1] / bound, legs.astype(np.int64), outside,
                         int(np.count_nonzero(~loaded)))


def actual_points(log: pd.DataFrame, scene: Scene) -> PyramidPoints:
    """The plant's GRF of both stance feet on every walking row, against the true friction under the foot."""
    legs = stance_legs(log)
    walking = legs[:, 0] >= 0
    rows = np.flatnonzero(walking)
    grf = np.stack([log[[f"grf_{leg}_{ax}" for ax in "xyz"]].to_numpy(float) for leg in LEG_NAMES], axis=1)
    feet_x = np.stack([log[f"foot_{leg}_x"].to_numpy(float) for leg in LEG_NAMES], axis=1)
    u = np.concatenate([grf[rows, legs[rows, j]] for j in range(2)])
    which = np.concatenate([legs[rows, j] for j in range(2)])
    mu = scene.mu_at(np.concatenate([feet_x[rows, legs[rows, j]] for j in range(2)]))
    return _points(ACTUAL, u, which, mu, scene, ACTUAL_VIOLATION_TOL_N)


def predicted_points(log: pd.DataFrame, scene: Scene) -> PyramidPoints:
    """The enforcer's predicted GRF of both stance feet (or the TIP model's at its command), against the
    friction the enforcers believe (``scene.model_mu_s``)."""
    legs = stance_legs(log)
    rows = np.flatnonzero(legs[:, 0] >= 0)
    pred = [log[[f"grf_pred_{i}_{ax}" for ax in "xyz"]].to_numpy(float)[rows] for i in (1, 2)]
    surface = False
    source = PREDICTED
    if not any(np.isfinite(p).all(axis=1).any() for p in pred):
        h = log[[f"h_w_{k}" for k in range(10)]].to_numpy(float)[rows]
        pred = [np.stack([(h[:, b + 1] - h[:, b]) / 2.0, (h[:, b + 3] - h[:, b + 2]) / 2.0,
                          h[:, b + 4] + scene.u_min_N], axis=1)
                for b in (0, 5)]
        surface, source = True, TIP_AT_COMMAND
    u = np.concatenate(pred)
    which = np.concatenate([legs[rows, j] for j in range(2)])
    mu = np.full(len(u), scene.model_mu_s)
    return _points(source, u, which, mu, scene, MODEL_VIOLATION_TOL_N, surface_frame=surface)


def run_points(log: pd.DataFrame, scene: Scene) -> tuple[PyramidPoints, PyramidPoints]:
    """``(actual, predicted)`` points of one log."""
    return actual_points(log, scene), predicted_points(log, scene)


def _percent(k: int, n: int) -> str:
    return f"{100.0 * k / n:.2g} %" if n else "-"


def counts_line(name: str, actual: PyramidPoints, predicted: PyramidPoints) -> str:
    """``"erg: actual 3 of 9000 outside (0.033 %), predicted 0 of 9000"``: one enforcer's counts."""
    return (f"`{name}`: actual {actual.n_outside} of {actual.n} outside ({_percent(actual.n_outside, actual.n)}), "
            f"{predicted.source} {predicted.n_outside} of {predicted.n}")


def caption(points: Mapping[str, tuple[PyramidPoints, PyramidPoints]]) -> str:
    """The report's caption of the figure, with every enforcer's counts."""
    below = {name: a.below_u_min for name, (a, _) in points.items()}
    return (
        "Every loaded stance-foot GRF sample of the run (stance feet with u_z >= u_min, one per foot and "
        "control step) in the cross-section of its friction pyramid: tangential components over mu u_z, surface "
        "frame, so the pyramid is the unit square. Blue: the plant's actual GRF against the true friction under "
        "the foot; orange: the enforcer's predicted GRF against the friction it believes (for an enforcer that "
        "predicts none, the TIP model's force at its command). Points outside the square are marked and counted "
        "(tolerance 1e-4 N); points beyond the axes are drawn on its edge. Outside: "
        + "; ".join(counts_line(name, a, p) for name, (a, p) in points.items())
        + ". Stance samples below u_min, not drawn: "
        + ", ".join(f"`{name}` {k}" for name, k in below.items())
        + "."
    )


def figure_pyramid(logs: Mapping[str, pd.DataFrame], scene: Scene, title: str,
                   points: Mapping[str, tuple[PyramidPoints, PyramidPoints]] | None = None):
    """One panel per enforcer: actual and predicted stance GRF in the pyramid's cross-section.

    Parameters
    ----------
    logs : mapping label -> DataFrame
        Per-enforcer logs (:mod:`bench.analysis.schema` columns).
    scene : Scene
        Friction (patches, the enforcers' belief), ``u_min`` and slope (:mod:`bench.report.scene`).
    title : str
    points : mapping, optional
        :func:`run_points` of each log, when already computed.

    Returns
    -------
    matplotlib.figure.Figure
        Each panel's legend holds its counts (``"actual outside: 3"``).
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    points = dict(points) if points is not None else {name: run_points(log, scene) for name, log in logs.items()}
    names = list(points)
    ncols = min(len(names), 5) or 1
    nrows = -(-len(names) // ncols) or 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols + 0.6, 4.0 * nrows + 0.6), squeeze=False)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    extent = max([1.25] + [float(np.max(np.abs(np.r_[p.x, p.y]))) * 1.05
                           for pair in points.values() for p in pair if p.n])
    lim = min(extent, 2.5)
    for ax, name in zip(axes.ravel(), names):
        actual, predicted = points[name]
        ax.fill([-1, 1, 1, -1], [-1, -1, 1, 1], color="0.93", zorder=0)
        ax.plot([-1, 1, 1, -1, -1], [-1, -1, 1, 1, -1], "k-", lw=1.0, zorder=1)
        for pts, colour, bad in ((actual, "C0", "C3"), (predicted, "C1", "m")):
            if not pts.n:
                continue
            x, y = np.clip(pts.x, -lim, lim), np.clip(pts.y, -lim, lim)
            ax.scatter(x[~pts.outside], y[~pts.outside], s=2, color=colour, alpha=0.25, lw=0, rasterized=True, zorder=2)
            if pts.n_outside:
                ax.scatter(x[pts.outside], y[pts.outside], s=14, marker="x", color=bad, lw=0.8, zorder=3)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel(r"$u_x / (\mu u_z)$")
        ax.set_ylabel(r"$u_y / (\mu u_z)$")
        ax.grid(alpha=0.3)
        handles = [Line2D([], [], ls="", marker="o", ms=4, color="C0"),
                   Line2D([], [], ls="", marker="x", ms=5, color="C3")]
        labels = [f"actual: {actual.n} samples", f"actual outside: {actual.n_outside}"]
        if predicted.n:
            handles += [Line2D([], [], ls="", marker="o", ms=4, color="C1"),
                        Line2D([], [], ls="", marker="x", ms=5, color="m")]
            labels += [f"{predicted.source}: {predicted.n}", f"{predicted.source} outside: {predicted.n_outside}"]
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=7, frameon=False)
    return _finish(fig, title)
