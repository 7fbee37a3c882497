"""The workspace rows' linearisation error over stance phases: ``python -m studies.workspace_linearisation
[SCENARIO] [ENFORCER] [PREVIEW_S ...]``.

The workspace rows (docs/tip.md "The workspace rows") take the stance legs' joints ``(r, phi, gamma)`` at the CoM
the command leads to within the preview ``T``, linearised about the current CoM: ``q(p_T) ~= q(p) + G (p_T - p)``
(the attitude held, the hip moving with the CoM, the stance foot fixed). This study measures that first-order
error on a run's own motion: at every walking row ``t`` whose stance pair still stands at ``t + T``, the CoM that
run actually reached at ``t + T`` is put into both the exact inverse kinematics (attitude held) and the
linearisation about ``t``; the difference, per joint and scaled to newtons as the rows are (``2 m / T^2``, the
angles times the leg length), is the error the rows carry. Prints its largest value and 99th percentile per joint
(docs/tip.md carries the output).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

import numpy as np

from governors import tip
from plant.state import TROT_PAIRS

_PAIRS = np.array(TROT_PAIRS, dtype=np.int64)
_LEGS = ("FR", "FL", "HR", "HL")


def log_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R_B`` (3, 3) from the logged ZYX angles (``R_z(yaw) R_y(pitch) R_x(roll)``)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def linearisation_errors(log, hip_offsets: np.ndarray, mass: float, preview_s: float) -> np.ndarray:
    """The linearisation errors ``(n, 2, 3)`` [N] (rows of the log, stance legs, joints ``r, phi, gamma``) of a run's
    ``log`` (:func:`bench.run`'s), the scaled ``|q_exact(p_{t+T}) - q_lin(p_{t+T})|`` at every walking row ``t``
    whose stance pair is the same (with the same feet) at ``t + T``."""
    t = log["time_s"].to_numpy()
    dt = float(np.median(np.diff(t)))
    lag = int(round(preview_s / dt))
    pair = log["stance_pair"].to_numpy()
    p = log[["p_x", "p_y", "p_z"]].to_numpy()
    ang = log[["roll_rad", "pitch_rad", "yaw_rad"]].to_numpy()
    feet_all = np.stack([log[[f"foot_{leg}_{c}" for c in "xyz"]].to_numpy() for leg in _LEGS], axis=1)
    s = 2.0 * mass / (preview_s * preview_s)
    out = []
    for k in range(len(t) - lag):
        j = k + lag
        if pair[k] < 0 or not np.all(pair[k:j + 1] == pair[k]):
            continue
        legs = _PAIRS[pair[k]]
        feet = feet_all[k, legs]
        if not np.allclose(feet, feet_all[j, legs], atol=1e-3):  # a foot lifted or slid: not one stance
            continue
        R = log_rotation(*ang[k])
        hips = p[k] + hip_offsets[legs] @ R.T
        q = tip.stance_joints(feet, hips, R)
        G = tip.stance_joint_gradients(feet, hips, R)
        dp = p[j] - p[k]
        exact = tip.stance_joints(feet, hips + dp, R)
        lin = q + np.einsum("ikc,c->ik", G, dp)
        err = np.abs(exact - lin)
        err[:, 1:] *= q[:, :1]  # angles as arcs of the leg length
        out.append(s * err)
    return np.array(out).reshape(-1, 2, 3)


def measure(scenario: str = "paper", enforcer: str = "none", preview_s: float = tip.DEFAULT_WORKSPACE_PREVIEW_S
            ) -> dict[str, float]:
    """The largest and the 99th-percentile linearisation error [N] per joint of ``scenario`` run with ``enforcer``
    (:func:`linearisation_errors`), with the rows' scale ``2 m / T^2`` [N/m]."""
    import bench
    from bench.scenario import load_scenario

    sc = load_scenario(scenario)
    run = bench.run(sc, enforcer)
    err = linearisation_errors(run.log, np.asarray(sc.husky.hip_offsets, dtype=float), sc.model.mass_kg, preview_s)
    out = {"scale_N_per_m": 2.0 * sc.model.mass_kg / preview_s ** 2, "samples": float(err.shape[0])}
    if not err.shape[0]:
        raise ValueError(f"no stance row of {scenario!r} lasts {preview_s} s: the preview must be shorter than "
                         "a stance phase")
    for k, name in enumerate(tip.WORKSPACE_JOINTS):
        e = err[:, :, k].ravel()
        out[f"max_{name}_N"] = float(e.max())
        out[f"p99_{name}_N"] = float(np.percentile(e, 99))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="paper")
    ap.add_argument("enforcer", nargs="?", default="none")
    ap.add_argument("preview_s", nargs="*", type=float, default=[tip.DEFAULT_WORKSPACE_PREVIEW_S])
    args = ap.parse_args(argv)
    for T in args.preview_s:
        m = measure(args.scenario, args.enforcer, T)
        print(f"{args.scenario} / {args.enforcer}, T = {T} s (scale {m['scale_N_per_m']:.1f} N/m, "
              f"{int(m['samples'])} stance rows):")
        for name in tip.WORKSPACE_JOINTS:
            print(f"  {name:13s} max {m[f'max_{name}_N']:.4g} N   p99 {m[f'p99_{name}_N']:.4g} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
