"""The picture of ``grfbench animate``: per enforcer a side and a top view of the robot, one shared timeline.

:class:`AnimationFigure` builds the figure once and :meth:`AnimationFigure.update` moves its artists to a
simulation time (nothing is redrawn from scratch, so a frame costs one canvas draw). Per enforcer:

* **side view** (x right, z up, seen from the robot's right): the ground (tilted on a slope, friction
  patches as coloured strips, tick marks every 0.1 m so that motion shows when the camera follows), the
  body box at its attitude, the legs (far side pale), the feet (filled in contact), each foot's actual
  GRF as an arrow from the foot (length :data:`GRF_ARROW_M_PER_WEIGHT` per body weight) coloured by its
  friction margin ``1 - max(|u_x|, |u_y|) / (mu u_z)`` (green: far from the limit, red: at or beyond it),
  the pyramid's edges ``+-mu`` beside it, a red ring around every loaded foot that slid since the previous
  frame (:data:`SLIDE_MARK_M`) with the distance its anchor was dragged meanwhile (plant odometer
  ``slid_<leg>_m``) named, a push as a red arrow on the body while it acts, the active events named;
* **top view** (x right, y up): the target reference's path over the whole run (``xr_px``, ``xr_py``: a dashed
  line, a circle or a figure eight on a path that steers, docs/gait.md "Paths and heading") with a marker at the
  frame's reference point, body, legs, feet and, per foot in contact, the pyramid's cross-section as a
  square of half-side ``mu u_z`` (scaled) with the tangential GRF as an arrow inside it: an arrow reaching
  the square's edge is a foot at its friction limit;
* **timeline** (all enforcers, bottom): where the target reference violates the model constraint
  (``min h_r < 0``: the constraint binds), where a loaded stance foot slides (the summary's
  friction-limit steps), the scenario's events, the clock.

The camera of a panel stays still when its body moves less than :data:`FOLLOW_TRAVEL_M` in the window,
else it follows the body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

from bench.analysis.metrics import loaded_stance_feet, stance_legs
from bench.report.scene import Scene
from plant.params import GRAVITY_MPS2
from plant.state import LEG_NAMES

VIEW_WIDTH_M = 1.3
"""x extent of each view [m]."""
SIDE_Z_M = (-0.08, 0.72)
"""z extent of the side view, relative to the ground under the camera's centre [m]."""
TOP_HALF_WIDTH_M = 0.27
"""Half the y extent of the top view [m]."""
GRF_ARROW_M_PER_WEIGHT = 0.4
"""Side view: length of a GRF arrow carrying the body weight ``m |g|`` [m] (a trot foot: about half)."""
SQUARE_HALF_M = 0.07
"""Top view: half-side of the pyramid square of a foot carrying half the body weight [m]."""
FOLLOW_TRAVEL_M = 0.4
"""Body travel in the window above which the camera follows the body [m]."""
SLIDE_MARK_M = 1e-4
"""A loaded foot is marked sliding when the plant flagged it at its friction limit since the previous frame
(a stance foot's ``sliding_i``) or its anchor was dragged more than this since then (any foot, e.g. while
standing) [m]."""
CELL_WIDTH_IN = 2.9
"""Width of one enforcer's panel [in]."""
MARGIN_CMAP = "RdYlGn"
"""Colour map of the friction margin (0 red: at the limit, 1 green: no tangential force)."""
MARGIN_LEVELS = 10
"""Discrete colours of the margin map (steps of 0.1: readable, and few colours keep a GIF small)."""

_NEAR, _FAR = "0.15", "0.62"  # leg colours in the side view: right legs (near the viewer), left legs
_SLIDE, _BIND, _PUSH = "#d62728", "#ffbf80", "#d62728"
_REFERENCE = "#6a3d9a"  # the path reference in the top view
_MIN_ARROW_M = 1e-4  # shorter arrows are hidden (a zero-length FancyArrowPatch has no direction)


@dataclass(frozen=True)
class Track:
    """One run's log as arrays, for drawing.

    Attributes
    ----------
    name : str
    time_s : ndarray (n,)
    p_m : ndarray (n, 3)
        Body CoM, world [m].
    R : ndarray (n, 3, 3)
        Body attitude (ZYX roll, pitch, yaw).
    feet_m : ndarray (n, 4, 3)
        Foot positions, world [m].
    grf_N : ndarray (n, 4, 3)
        Actual GRF, world [N].
    slid_m : ndarray (n, 4)
        Plant sliding odometers [m].
    leg_sliding_count : ndarray (n + 1, 4) of int
        Rows before row ``k`` in which leg ``j`` was a stance foot at its friction limit (the plant's
        ``sliding_i`` flag): ``count[b + 1] - count[a + 1]`` counts the rows ``a < r <= b``.
    binds : ndarray (n,) of bool
        The target violates the model constraint (``h_r_min < 0``).
    sliding : ndarray (n,) of bool
        A loaded stance foot slides (friction-limit step).
    reference_m : ndarray (n, 2)
        The target reference's horizontal position ``(xr_px, xr_py)``, world [m].
    """

    name: str
    time_s: np.ndarray
    p_m: np.ndarray
    R: np.ndarray
    feet_m: np.ndarray
    grf_N: np.ndarray
    slid_m: np.ndarray
    leg_sliding_count: np.ndarray
    binds: np.ndarray
    sliding: np.ndarray
    reference_m: np.ndarray

    @classmethod
    def from_log(cls, name: str, log: pd.DataFrame, u_min_N: float) -> "Track":
        """The arrays of a :mod:`bench.analysis.schema` log."""
        def cols(names):
            return log[list(names)].to_numpy(float)

        legs = stance_legs(log)
        loaded = loaded_stance_feet(log, u_min_N)
        rows = np.arange(len(log))
        sliding = np.zeros(len(log), dtype=bool)
        leg_sliding = np.zeros((len(log), 4), dtype=np.int64)
        for j in range(2):
            ok = legs[:, j] >= 0
            flag = log[f"sliding_{j + 1}"].to_numpy(bool)
            sliding[rows[ok]] |= flag[ok] & loaded[rows[ok], legs[ok, j]]
            leg_sliding[rows[ok], legs[ok, j]] |= flag[ok]
        h_r = log["h_r_min"].to_numpy(float)
        return cls(
            name=name,
            time_s=log["time_s"].to_numpy(float),
            p_m=cols(f"p_{a}" for a in "xyz"),
            R=rotations(*(log[c].to_numpy(float) for c in ("roll_rad", "pitch_rad", "yaw_rad"))),
            feet_m=cols(f"foot_{leg}_{a}" for leg in LEG_NAMES for a in "xyz").reshape(-1, 4, 3),
            grf_N=cols(f"grf_{leg}_{a}" for leg in LEG_NAMES for a in "xyz").reshape(-1, 4, 3),
            slid_m=cols(f"slid_{leg}_m" for leg in LEG_NAMES),
            leg_sliding_count=np.vstack([np.zeros((1, 4), dtype=np.int64), np.cumsum(leg_sliding, axis=0)]),
            binds=np.nan_to_num(h_r, nan=1.0) < 0.0,
            sliding=sliding,
            reference_m=cols(("xr_px", "xr_py")),
        )

    def row_at(self, t_s: float) -> int:
        """The last row at or before ``t_s`` (0 before the first)."""
        return max(0, int(np.searchsorted(self.time_s, t_s, side="right")) - 1)

    def ended_at(self, t_s: float) -> bool:
        """``t_s`` lies after the log's last control step (the run fell or ended)."""
        dt = self.time_s[1] - self.time_s[0] if len(self.time_s) > 1 else 0.0
        return t_s > self.time_s[-1] + dt


def rotations(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """``R = R_z(yaw) R_y(pitch) R_x(roll)`` per row (n, 3, 3), the ZYX angles of the log."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    R = np.empty((len(roll), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -sp, cp * sr, cp * cr
    return R


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2-D ``points`` (n, 2), counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, float)))

    def half(seq):
        out: list = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def friction_margin(u_surface: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``1 - max(|u_x|, |u_y|) / (mu u_z)`` per foot [-] (surface-frame force; NaN without normal force)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(u_surface[..., 2] > 0.0,
                        1.0 - np.maximum(np.abs(u_surface[..., 0]), np.abs(u_surface[..., 1]))
                        / (mu * u_surface[..., 2]),
                        np.nan)


class _Panel:
    """The side and top view of one enforcer."""

    def __init__(self, fig, side, top, track: Track, scene: Scene, window: tuple[float, float], cmap, norm):
        from matplotlib.collections import LineCollection
        from matplotlib.patches import FancyArrowPatch, Polygon

        self.side, self.top, self.track, self.scene, self.cmap, self.norm = side, top, track, scene, cmap, norm
        weight = scene.mass_kg * float(np.linalg.norm(GRAVITY_MPS2))
        self.side_scale = GRF_ARROW_M_PER_WEIGHT / weight  # m per N
        self.top_scale = SQUARE_HALF_M / (scene.mu_s * weight / 2.0)  # m per N of tangential force
        self.rotation = scene.surface_rotation()
        r0, r1 = track.row_at(window[0]), track.row_at(window[1])
        x = track.p_m[r0:r1 + 1, 0]
        self.follow = bool(x.size and np.ptp(x) > FOLLOW_TRAVEL_M)
        self.fixed_x = float(0.5 * (x.min() + x.max())) if x.size else 0.0
        self.fixed_y = float(np.mean(track.p_m[r0:r1 + 1, 1])) if x.size else 0.0
        travel = (float(x.min()) - VIEW_WIDTH_M, float(x.max()) + VIEW_WIDTH_M) if x.size else (-2.0, 2.0)
        self._draw_ground(travel)
        self.reference, self.reference_point = self._draw_reference()
        for ax in (side, top):
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_aspect("equal", adjustable="box")
        side.set_title(track.name, fontsize=10, pad=3)
        side.text(0.01, 0.97, "side", transform=side.transAxes, fontsize=6, color="0.4", va="top")
        top.text(0.01, 0.95, "top", transform=top.transAxes, fontsize=6, color="0.4", va="top")
        self.body = [ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, fc="#8fa9c8", ec="#2b4a6f", lw=1.0, zorder=3))
                     for ax in (side, top)]
        leg_colours = [_NEAR if leg.startswith(("FR", "HR")) else _FAR for leg in LEG_NAMES]
        self.legs_side = side.add_collection(LineCollection([], colors=leg_colours, lw=2.0, zorder=2))
        self.legs_top = top.add_collection(LineCollection([], colors="0.35", lw=1.5, zorder=2))
        self.cones = side.add_collection(LineCollection([], colors="0.45", lw=0.6, linestyles="--", zorder=4))
        self.squares = top.add_collection(LineCollection([], colors="0.3", lw=0.7, zorder=4))
        self.feet = [ax.scatter(np.zeros(4), np.zeros(4), s=14, c="k", edgecolors="k", lw=0.8, zorder=5)
                     for ax in (side, top)]
        self.rings = [ax.scatter([], [], s=90, facecolors="none", edgecolors=_SLIDE, lw=1.5, zorder=6)
                      for ax in (side, top)]
        arrow = dict(arrowstyle="-|>", mutation_scale=8, lw=1.6, zorder=7, shrinkA=0, shrinkB=0)
        self.arrows_side = [side.add_patch(FancyArrowPatch((0, 0), (0, 0), **arrow)) for _ in LEG_NAMES]
        self.arrows_top = [top.add_patch(FancyArrowPatch((0, 0), (0, 0), **{**arrow, "mutation_scale": 6, "lw": 1.3}))
                           for _ in LEG_NAMES]
        push = dict(arrowstyle="-|>", mutation_scale=12, lw=2.5, color=_PUSH, zorder=8, shrinkA=0, shrinkB=0)
        self.pushes = [(event, side.add_patch(FancyArrowPatch((0, 0), (0, 0), **push)),
                        top.add_patch(FancyArrowPatch((0, 0), (0, 0), **push)))
                       for event in scene.events if event.force_N is not None]
        self.status = side.text(0.99, 0.97, "", transform=side.transAxes, ha="right", va="top", fontsize=7,
                                color=_SLIDE, zorder=9)
        self.events = side.text(0.01, 0.88, "", transform=side.transAxes, ha="left", va="top", fontsize=7, color=_PUSH,
                                zorder=9)
        self._scale_bar(fig)

    # ------------------------------------------------------------ static parts
    def _draw_ground(self, travel: tuple[float, float]) -> None:
        from matplotlib.patches import Polygon

        scene, side, top = self.scene, self.side, self.top
        xs = np.array(travel)
        zs = scene.ground_z(xs)
        depth = 0.06
        side.add_patch(Polygon([[xs[0], zs[0]], [xs[1], zs[1]], [xs[1], zs[1] - 5], [xs[0], zs[0] - 5]],
                               fc="0.88", ec="none", zorder=0))
        side.plot(xs, zs, color="0.2", lw=1.0, zorder=1)
        ticks = np.arange(math.floor(xs[0] * 10) / 10, xs[1], 0.1)
        tz = scene.ground_z(ticks)
        side.vlines(ticks, tz - 0.015, tz, color="0.5", lw=0.6, zorder=1)
        top.set_facecolor("0.95")
        top.vlines(ticks, -10, 10, color="0.85", lw=0.6, zorder=0)
        for patch in scene.patches:
            px = np.array([patch.x_min_m, patch.x_max_m])
            pz = scene.ground_z(px)
            side.add_patch(Polygon([[px[0], pz[0]], [px[1], pz[1]], [px[1], pz[1] - depth], [px[0], pz[0] - depth]],
                                   fc="#9ecae1", ec="#3182bd", lw=0.6, zorder=1))
            side.text(px.mean(), scene.ground_z(px.mean()) - depth / 2, f"$\\mu_s$={patch.mu_s:g}",
                      ha="center", va="center", fontsize=6, color="#08519c", zorder=1, clip_on=True)
            top.axvspan(px[0], px[1], color="#9ecae1", alpha=0.6, lw=0, zorder=0)

    def _draw_reference(self):
        """The reference's path over the whole run in the top view (a dashed line) and the marker of the frame's
        reference point (moved by :meth:`update`). Returns ``(line, marker)``."""
        path = self.track.reference_m
        (line,) = self.top.plot(path[:, 0], path[:, 1], color=_REFERENCE, lw=0.8, ls="--", zorder=1)
        marker = self.top.scatter(path[:1, 0], path[:1, 1], s=12, marker="x", c=_REFERENCE, lw=0.9, zorder=6)
        return line, marker

    def _scale_bar(self, fig) -> None:
        from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

        self.side.add_artist(AnchoredSizeBar(self.side.transData, 0.2, "0.2 m", "lower right", pad=0.3, frameon=False,
                                             size_vertical=0.004, fontproperties={"size": 6}))

    # ------------------------------------------------------------ per frame
    def update(self, t_s: float, t_prev_s: float) -> None:
        """Move every artist to the state at ``t_s``; slides are counted since ``t_prev_s``."""
        track = self.track
        row = track.row_at(t_s)
        prev = track.row_at(t_prev_s)
        p, R, feet, grf = track.p_m[row], track.R[row], track.feet_m[row], track.grf_N[row]
        self._follow(p)
        self.reference_point.set_offsets(track.reference_m[row:row + 1])
        self._draw_body(p, R, feet)
        contact = grf[:, 2] > 1e-9
        slid, drag = self._draw_feet(row, prev, feet, grf, contact)
        self._draw_forces(feet, grf, contact)
        self._draw_pushes(p, t_s)
        self._write_status(t_s, slid, drag)

    def _follow(self, p: np.ndarray) -> None:
        """The views' limits: centred on the body at ``p`` (or fixed, when the panel does not follow it)."""
        cx = float(p[0]) if self.follow else self.fixed_x
        cz = float(self.scene.ground_z(cx))
        self.side.set_xlim(cx - VIEW_WIDTH_M / 2, cx + VIEW_WIDTH_M / 2)
        self.side.set_ylim(cz + SIDE_Z_M[0], cz + SIDE_Z_M[1])
        self.top.set_xlim(cx - VIEW_WIDTH_M / 2, cx + VIEW_WIDTH_M / 2)
        cy = float(p[1]) if self.follow else self.fixed_y
        self.top.set_ylim(cy - TOP_HALF_WIDTH_M, cy + TOP_HALF_WIDTH_M)

    def _draw_body(self, p: np.ndarray, R: np.ndarray, feet: np.ndarray) -> None:
        """The body box (at ``p``, attitude ``R``) and the legs from the hips to the feet, in both views."""
        half = self.scene.body_box_m / 2.0
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        world = p + corners @ R.T
        self.body[0].set_xy(convex_hull(world[:, [0, 2]]))
        self.body[1].set_xy(convex_hull(world[:, [0, 1]]))
        hips = p + self.scene.hip_offsets_m @ R.T
        self.legs_side.set_segments([[hips[i, [0, 2]], feet[i, [0, 2]]] for i in range(4)])
        self.legs_top.set_segments([[hips[i, [0, 1]], feet[i, [0, 1]]] for i in range(4)])

    def _draw_feet(self, row: int, prev: int, feet: np.ndarray, grf: np.ndarray,
                   contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The feet (filled in contact) and a ring on each loaded foot that slid since row ``prev``; returns which
        feet slid and how far (4,) [m]."""
        track = self.track
        colours = np.where(contact, "k", "white")
        for view, cols in zip(self.feet, ((0, 2), (0, 1))):
            view.set_offsets(feet[:, cols])
            view.set_facecolors(colours)
        drag = track.slid_m[row] - track.slid_m[prev]
        flagged = track.leg_sliding_count[row + 1] - track.leg_sliding_count[prev + 1] > 0
        slid = (flagged | (drag > SLIDE_MARK_M)) & (grf[:, 2] >= self.scene.u_min_N)
        for view, cols in zip(self.rings, ((0, 2), (0, 1))):
            view.set_offsets(feet[slid][:, cols] if slid.any() else np.empty((0, 2)))
        return slid, drag

    def _draw_forces(self, feet: np.ndarray, grf: np.ndarray, contact: np.ndarray) -> None:
        """Each contact force as an arrow coloured by its friction margin, with its friction cone (side view) and
        pyramid (top view)."""
        u_s = grf @ self.rotation.T  # surface frame
        mu = self.scene.mu_at(feet[:, 0])
        margin = friction_margin(u_s, mu)
        colour = self.cmap(self.norm(np.clip(np.nan_to_num(margin, nan=1.0), 0.0, 1.0)))
        tangent, normal = self.rotation[0], self.rotation[2]
        cones, squares = [], []
        for i in range(4):
            side_arrow, top_arrow = self.arrows_side[i], self.arrows_top[i]
            on = bool(contact[i])
            side_arrow.set_visible(on)
            top_arrow.set_visible(on)
            if not on:
                continue
            f = feet[i]
            tip = f + self.side_scale * grf[i]
            side_arrow.set_positions((f[0], f[2]), (tip[0], tip[2]))
            side_arrow.set_color(colour[i])
            side_arrow.set_visible(math.hypot(tip[0] - f[0], tip[2] - f[2]) > _MIN_ARROW_M)  # no zero-length arrows
            length = self.side_scale * float(np.linalg.norm(grf[i]))
            for sign in (-1.0, 1.0):
                edge = normal + sign * mu[i] * tangent
                edge = edge / np.linalg.norm(edge) * length
                cones.append([(f[0], f[2]), (f[0] + edge[0], f[2] + edge[2])])
            h = self.top_scale * mu[i] * u_s[i, 2]
            squares.append([(f[0] - h, f[1] - h), (f[0] + h, f[1] - h), (f[0] + h, f[1] + h), (f[0] - h, f[1] + h),
                            (f[0] - h, f[1] - h)])
            top_arrow.set_positions((f[0], f[1]),
                                    (f[0] + self.top_scale * u_s[i, 0], f[1] + self.top_scale * u_s[i, 1]))
            top_arrow.set_color(colour[i])
            top_arrow.set_visible(self.top_scale * math.hypot(u_s[i, 0], u_s[i, 1]) > _MIN_ARROW_M)
        self.cones.set_segments(cones)
        self.squares.set_segments(squares)

    def _draw_pushes(self, p: np.ndarray, t_s: float) -> None:
        """An arrow onto the body at ``p`` for each push acting at ``t_s``."""
        for event, side_arrow, top_arrow in self.pushes:
            on = event.active(t_s)
            side_arrow.set_visible(on)
            top_arrow.set_visible(on)
            if on:
                direction = event.force_N / max(float(np.linalg.norm(event.force_N)), 1e-12)
                tail = p - 0.35 * direction
                side_arrow.set_positions((tail[0], tail[2]), (p[0], p[2]))
                top_arrow.set_positions((tail[0], tail[1]), (p[0], p[1]))
                # a lateral push shows from the top only
                side_arrow.set_visible(math.hypot(direction[0], direction[2]) > 0.1)
                top_arrow.set_visible(math.hypot(direction[0], direction[1]) > 0.1)

    def _write_status(self, t_s: float, slid: np.ndarray, drag: np.ndarray) -> None:
        """The events in effect at ``t_s``, and the run's end or the feet sliding."""
        self.events.set_text("\n".join(e.label for e in self.scene.active_events(t_s)))
        if self.track.ended_at(t_s):
            self.status.set_text(f"run ended at {self.track.time_s[-1]:.2f} s (fell)")
        elif slid.any():
            self.status.set_text("sliding: " + ", ".join(f"{leg} {1e3 * d:.2f} mm"
                                                         for leg, s, d in zip(LEG_NAMES, slid, drag) if s))
        else:
            self.status.set_text("")


class AnimationFigure:
    """The whole figure: one :class:`_Panel` per track in a grid, the timeline and the clock below.

    Parameters
    ----------
    tracks : mapping label -> Track
    scene : Scene
    window : (t0, t1) [s]
        The animated time window (the timeline's extent; fixed cameras are centred on it).
    speed : float
        Playback speed (shown beside the clock).
    """

    def __init__(self, tracks: Mapping[str, Track], scene: Scene, window: tuple[float, float], speed: float):
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
        from matplotlib.colors import Normalize

        self.tracks = dict(tracks)
        n = len(self.tracks)
        ncols = n if n <= 4 else math.ceil(n / math.ceil(n / 4))
        nrows = math.ceil(n / ncols)
        side_h = CELL_WIDTH_IN * (SIDE_Z_M[1] - SIDE_Z_M[0]) / VIEW_WIDTH_M
        top_h = CELL_WIDTH_IN * 2 * TOP_HALF_WIDTH_M / VIEW_WIDTH_M
        title_h, gap, clock_h = 0.22, 0.06, 0.32
        timeline_h = 0.4 + 0.14 * n
        bottom_h = 0.5
        width = ncols * CELL_WIDTH_IN + 0.3
        height = clock_h + nrows * (title_h + side_h + gap + top_h + 0.08) + timeline_h + bottom_h
        self.fig = fig = plt.figure(figsize=(width, height))
        self.cmap = matplotlib.colormaps[MARGIN_CMAP].resampled(MARGIN_LEVELS)
        self.norm = Normalize(0.0, 1.0)

        def box(left, top_in, w, h):  # inches from the top-left corner -> figure fraction
            return [left / width, 1.0 - (top_in + h) / height, w / width, h / height]

        self.panels = []
        for k, track in enumerate(self.tracks.values()):
            r, c = divmod(k, ncols)
            left = 0.15 + c * CELL_WIDTH_IN + 0.04
            top_in = clock_h + r * (title_h + side_h + gap + top_h + 0.08) + title_h
            w = CELL_WIDTH_IN - 0.08
            side = fig.add_axes(box(left, top_in, w, side_h * w / CELL_WIDTH_IN))
            top = fig.add_axes(box(left, top_in + side_h * w / CELL_WIDTH_IN + gap, w, top_h * w / CELL_WIDTH_IN))
            self.panels.append(_Panel(fig, side, top, track, scene, window, self.cmap, self.norm))

        tl_top = clock_h + nrows * (title_h + side_h + gap + top_h + 0.08) + 0.15
        self.timeline = tl = fig.add_axes(box(0.15 + 0.75, tl_top, width - 0.3 - 0.75 - 1.6, timeline_h - 0.15))
        self._draw_timeline(scene, window)
        cax = fig.add_axes(box(width - 1.35, tl_top, 1.1, 0.09))
        bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=self.norm, cmap=self.cmap), cax=cax,
                           orientation="horizontal")
        bar.set_ticks([0.0, 0.5, 1.0])
        bar.ax.tick_params(labelsize=6, length=2, pad=1)
        bar.set_label("GRF friction margin\n" r"$1 - \max(|u_x|,|u_y|)/(\mu u_z)$", fontsize=6, labelpad=2)
        self.clock = fig.text(0.5, 1.0 - 0.06 / height, "", ha="center", va="top", fontsize=11, family="monospace")
        self.speed = speed
        del tl

    def _draw_timeline(self, scene: Scene, window: tuple[float, float]) -> None:
        from matplotlib.patches import Patch as LegendPatch
        from matplotlib.transforms import blended_transform_factory

        tl = self.timeline
        names = list(self.tracks)
        for k, track in enumerate(self.tracks.values()):
            y = len(names) - 1 - k
            for mask, colour, height in ((track.binds, _BIND, 0.8), (track.sliding, _SLIDE, 0.45)):
                spans = mask_spans(mask, track.time_s)
                if spans:
                    tl.broken_barh(spans, (y - height / 2, height), color=colour, lw=0)
        above = blended_transform_factory(tl.transData, tl.transAxes)
        for event in scene.events:
            end = min(event.t_s + event.duration_s, window[1])
            tl.axvspan(event.t_s, max(end, event.t_s + 1e-3), color="0.6", alpha=0.35, lw=0)
            if window[0] <= event.t_s <= window[1]:
                tl.text(event.t_s, 1.02, event.label, transform=above, fontsize=6.5, va="bottom", color="0.25")
        tl.set_xlim(*window)
        tl.set_ylim(-0.6, len(names) - 0.4)
        tl.set_yticks(range(len(names)), list(reversed(names)), fontsize=6.5)
        tl.tick_params(axis="x", labelsize=6.5, length=2, pad=1)
        tl.set_xlabel("time [s]", fontsize=6.5, labelpad=1)
        self.cursor = tl.axvline(window[0], color="k", lw=1.0)
        handles = [LegendPatch(color=_BIND, label="target outside model pyramid (min $h_r$ < 0)"),
                   LegendPatch(color=_SLIDE, label="loaded stance foot sliding")]
        width, height = self.fig.get_size_inches()
        self.fig.legend(handles=handles, fontsize=6.5, loc="lower left", bbox_to_anchor=(0.9 / width, 0.04 / height),
                        ncol=2, frameon=False, borderaxespad=0.0, handlelength=1.2)

    def key_colours(self) -> list[tuple[int, int, int]]:
        """RGB (0-255) of the colours a frame must show exactly: the margin levels and the marks."""
        from matplotlib.colors import to_rgb

        levels = [self.cmap((k + 0.5) / MARGIN_LEVELS) for k in range(MARGIN_LEVELS)]
        named = ["white", "black", _SLIDE, _BIND, _NEAR, _FAR, "#8fa9c8", "#2b4a6f", "0.88", "0.95", "#9ecae1",
                 _REFERENCE]
        return [tuple(int(round(255 * v)) for v in to_rgb(c)) for c in levels + named]

    @property
    def pixel_size(self) -> tuple[int, int]:
        """(width, height) of a frame at the figure's dpi [px]."""
        w, h = self.fig.get_size_inches() * self.fig.dpi
        return int(round(w)), int(round(h))

    def update(self, t_s: float, t_prev_s: float) -> None:
        """Every panel, the cursor and the clock at simulation time ``t_s``."""
        for panel in self.panels:
            panel.update(t_s, t_prev_s)
        self.cursor.set_xdata([t_s, t_s])
        self.clock.set_text(f"t = {t_s:6.3f} s" + (f"   ({self.speed:g}x)" if self.speed != 1.0 else ""))

    def close(self) -> None:
        """Release the figure."""
        import matplotlib.pyplot as plt

        plt.close(self.fig)


def mask_spans(mask: np.ndarray, time_s: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of ``mask`` as ``(start, width)`` in time [s] (each row lasts one control step)."""
    if not mask.any():
        return []
    dt = float(time_s[1] - time_s[0]) if len(time_s) > 1 else 0.0
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(float(time_s[a]), float(time_s[b - 1] - time_s[a] + dt)) for a, b in zip(edges[::2], edges[1::2])]
