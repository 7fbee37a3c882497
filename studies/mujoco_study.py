"""The measurements behind the MuJoCo plant's options (docs/mujoco.md): ``python -m studies.mujoco_study``.

Four tables, printed as Markdown (``--out FILE`` also writes every figure as JSON):

1. **standing**: penetration and normal-force split of the standing robot against the HROM's
   ``weight / (4 k_gz)``, per ``solref`` time constant, and a 5 mm drop on both plants;
2. **push**: the standing robot pushed sideways at the contact points' height with 0.5 and 1.1 of the
   friction limit ``mu_s m g`` (mu_s = 0.2): the contact points' creep after the transient, and the
   distance covered against the Coulomb prediction, per contact option;
3. **trot**: ``short`` with ``none``: friction-limit rows, sliding and foot motion per option, and the HROM's;
4. **speed**: one compiled ``mj_step``, one physics step (servos, step, contacts), and the closed loop on
   ``paper`` with ``none`` on both plants, interleaved.

Every option not named in a row is the default of :class:`plant.mujoco.MujocoParams`. Nothing imports this module.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from numba import njit

from bench.loop.run import run
from plant import state as S
from plant.mujoco import MujocoParams, MujocoPlant
from plant.mujoco import fast as mf
from plant.params import GRAVITY_MPS2, GroundParams

SOLREF_TIMECONSTANTS = (0.01, 0.015, 0.019, 0.025)
PUSH_VARIANTS: tuple[tuple[str, dict], ...] = (
    ("default", {}),
    ("noslip_iterations = 0", {"noslip_iterations": 0}),
    ("noslip_iterations = 0, impratio = 1", {"noslip_iterations": 0, "impratio": 1.0}),
    ("impratio = 1", {"impratio": 1.0}),
    ("impratio = 100", {"impratio": 100.0}),
    ("cone = pyramidal, impratio = 1", {"cone": "pyramidal", "impratio": 1.0}),
    ("cone = pyramidal", {"cone": "pyramidal"}),
    ("integrator = implicitfast", {"integrator": "implicitfast"}),
    ("friction_timeconst_s = 0.019", {"friction_timeconst_s": 0.019}),
    ("friction_timeconst_s = 0.0005", {"friction_timeconst_s": 0.0005}),
)
TROT_VARIANTS: tuple[tuple[str, dict], ...] = (
    ("default", {}),
    ("integrator = implicitfast", {"integrator": "implicitfast"}),
    ("integrator = implicitfast, friction_timeconst_s = 0.019",
     {"integrator": "implicitfast", "friction_timeconst_s": 0.019}),
    ("friction_timeconst_s = 0.019", {"friction_timeconst_s": 0.019}),
    ("friction_timeconst_s = 0.005", {"friction_timeconst_s": 0.005}),
    ("friction_timeconst_s = 0.0005", {"friction_timeconst_s": 0.0005}),
    ("foot_radius_m = 0.01", {"foot_radius_m": 0.01}),
)


def _hold(plant: MujocoPlant, seconds: float, q0: np.ndarray) -> None:
    for _ in range(int(round(seconds / plant.dt_s))):
        plant.step(plant.hold_joints(q0))


def standing(timeconst_s: float) -> dict:
    """Penetration and normal-force split after 0.5 s of standing with the legs held."""
    plant = MujocoPlant(params=MujocoParams(solref_timeconst_s=timeconst_s))
    _hold(plant, 0.5, plant.state()[S.Q_LEGS].copy())
    c = plant.contacts()
    weight = plant.husky.weight_N
    return {"solref_timeconst_s": timeconst_s, "depth_mm": float(c["depth_m"].mean() * 1e3),
            "hrom_depth_mm": weight / (4.0 * plant.ground.k_gz) * 1e3,
            "force_sum_over_weight": float(c["force_N"][:, 2].sum() / weight),
            "split_max_error": float(np.abs(c["force_N"][:, 2] / (weight / 4) - 1.0).max())}


def drop(height_m: float = 0.005, seconds: float = 0.3) -> dict:
    """The robot dropped from ``height_m`` above touching, legs held, on both plants: lowest and final CoM height
    [mm]."""
    from plant.hrom import HROM

    plant = MujocoPlant()
    hrom = HROM(plant.husky, plant.ground)
    x = hrom.standing_state(plant.husky.leg_length, preload=False)
    x[S.I_POS + 2] += height_m
    x = hrom.with_contact_at_feet(x)
    plant.reset(x)
    q0 = x[S.Q_LEGS].copy()
    kp, kd = plant.gait.joint_kp_1ps2, plant.gait.joint_kd_1ps
    zh, zm = [], []
    for _ in range(int(round(seconds / plant.dt_s))):
        x = hrom.step(x, kp * (q0 - x[S.Q_LEGS]) - kd * x[S.QD_LEGS], plant.dt_s)
        plant.step(plant.hold_joints(q0))
        zh.append(x[S.I_POS + 2])
        zm.append(plant.state()[S.I_POS + 2])
    return {"drop_mm": height_m * 1e3, "hrom_lowest_mm": min(zh) * 1e3, "mujoco_lowest_mm": min(zm) * 1e3,
            "hrom_final_mm": zh[-1] * 1e3, "mujoco_final_mm": zm[-1] * 1e3}


def push(fraction: float, options: dict, settle_s: float = 0.5, watch_s: float = 0.2) -> dict:
    """Push at ``fraction`` of the friction limit (mu_s = 0.2), at the contact points' height."""
    plant = MujocoPlant(ground=GroundParams(mu_s=0.2), params=MujocoParams(**options))
    q0 = plant.state()[S.Q_LEGS].copy()
    _hold(plant, 0.2, q0)
    force = fraction * plant.ground.mu_s * plant.husky.weight_N
    height = plant.state()[S.I_POS + 2] + plant.params.foot_radius_m
    plant.push([0.0, force, 0.0], [height * force, 0.0, 0.0])
    y0 = plant.state()[S.I_POS + 1]
    if fraction > 1.0:
        _hold(plant, watch_s, q0)
        expected = 0.5 * (fraction - 1.0) * plant.ground.mu_s * abs(GRAVITY_MPS2[2]) * watch_s**2
        return {"fraction": fraction, "covered_mm": float((plant.state()[S.I_POS + 1] - y0) * 1e3),
                "coulomb_mm": expected * 1e3}
    _hold(plant, settle_s, q0)
    slip = []
    p0 = plant.state()[S.POSITION].copy()
    for _ in range(int(round(watch_s / plant.dt_s))):
        plant.step(plant.hold_joints(q0))
        c = plant.contacts()
        slip.append(np.hypot(c["slip_mps"][:, 0], c["slip_mps"][:, 1]).max())
    drift = np.linalg.norm(plant.state()[S.POSITION] - p0) / watch_s
    return {"fraction": fraction, "contact_creep_mmps": float(np.mean(slip) * 1e3),
            "body_drift_mmps": float(drift * 1e3)}


def trot(options: dict | None) -> dict:
    """``short`` with ``none`` on MuJoCo with ``options`` (None: on the HROM)."""
    overrides = {} if options is None else {"plant.backend": "mujoco", **{f"mujoco.{k}": v for k, v in options.items()}}
    s = run("short", "none", **overrides).summary
    return {k: s[k] for k in ("fell", "mean_speed_mps", "friction_limit_steps", "sliding_distance_m", "slip_distance_m",
                              "friction_ratio_max")}


def speed(repetitions: int = 5) -> dict:
    """Per-step costs [us] and the paper loop's physics steps per second on both plants (interleaved)."""
    plant = MujocoPlant()
    q0 = plant.state()[S.Q_LEGS].copy()
    mj = plant.handles()
    u = np.zeros(12)
    per_step, per_mj = [], []
    for _ in range(repetitions):
        start = time.perf_counter()
        for _ in range(2000):
            u[:] = plant.hold_joints(q0)
            mf.physics_step(mj, plant.qpos, plant.qvel, plant.ctrl, plant.sensordata, plant.live_state, u,
                            plant.gait.joint_kp_1ps2, plant.gait.joint_kd_1ps, plant.dt_s, plant.contact_array)
        per_step.append((time.perf_counter() - start) / 2000 * 1e6)
        plant.ctrl[:] = q0[[4 * j + leg for leg in range(4) for j in range(3)]]  # servo set-points: hold q0
        start = time.perf_counter()
        _steps(mj, 2000)
        per_mj.append((time.perf_counter() - start) / 2000 * 1e6)
    loops: dict[str, list[float]] = {"hrom": [], "mujoco": []}
    for _ in range(repetitions):
        for backend in loops:
            loops[backend].append(run("paper", "none", **{"plant.backend": backend}).summary["loop_steps_per_s"])
    return {"mj_step_us": statistics.median(per_mj), "physics_step_from_python_us": statistics.median(per_step),
            **{f"paper_none_{b}_steps_per_s": statistics.median(v) for b, v in loops.items()},
            **{f"paper_none_{b}_all": v for b, v in loops.items()}}


@njit(cache=True)
def _steps(handles, count):
    """``count`` bare ``mj_step`` calls."""
    for _ in range(count):
        mf.mj_step(handles)


def _table(rows: list[dict], columns: list[str]) -> str:
    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join(["--"] * len(columns)) + "|"]
    lines += ["| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m studies.mujoco_study", description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="standing,push,trot,speed", help="comma-separated tables to make")
    parser.add_argument("--out", default="", help="also write the figures as JSON here")
    args = parser.parse_args(argv)
    which = set(args.only.split(","))
    out: dict[str, object] = {"defaults": asdict(MujocoParams())}
    if "standing" in which:
        rows = [standing(tc) for tc in SOLREF_TIMECONSTANTS]
        out["standing"] = rows
        print("## Standing\n\n" + _table(rows, list(rows[0])) + "\n")
        out["drop"] = drop()
        print("Drop: " + ", ".join(f"{k} {v:.3f}" for k, v in out["drop"].items()) + "\n")
    if "push" in which:
        rows = []
        for label, options in PUSH_VARIANTS:
            below, above = push(0.5, options), push(1.1, options)
            rows.append({"options": label, "creep at 0.5 [mm/s]": below["contact_creep_mmps"],
                         "body drift at 0.5 [mm/s]": below["body_drift_mmps"],
                         "covered at 1.1 [mm]": above["covered_mm"], "Coulomb [mm]": above["coulomb_mm"]})
        out["push"] = rows
        print("## Push\n\n" + _table(rows, list(rows[0])) + "\n")
    if "trot" in which:
        rows = ([{"plant": "HROM", **trot(None)}]
                + [{"plant": f"MuJoCo, {label}", **trot(o)} for label, o in TROT_VARIANTS])
        out["trot"] = rows
        print("## Trot (`short`, `none`)\n\n" + _table(rows, list(rows[0])) + "\n")
    if "speed" in which:
        out["speed"] = speed()
        print("## Speed\n\n" + "\n".join(f"* {k}: {v}" for k, v in out["speed"].items()) + "\n")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":  # pragma: no cover
    main()
