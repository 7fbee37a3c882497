"""Synthetic closed-loop logs, summaries and report inputs that follow the declared schemas (no closed loop run)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bench.analysis.schema import COLUMN_NAMES, DTYPES
from bench.store import summary
from bench.store.metadata import collect_metadata
from bench.store.summary import ResultsTable
from bench.timing.replay import replay_timing, synthetic_observations
from governors.none import NoEnforcer
from plant.state import LEG_NAMES


def synthetic_log(n: int = 400, *, seed: int = 0, mu_s: float = 0.2, dt_s: float = 1e-3) -> pd.DataFrame:
    """A log that follows bench/analysis/schema.py: forward walk at 0.2 m/s, trot pairs alternating every 0.25 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt_s
    pair = ((t // 0.25).astype(int) % 2).astype(np.int8)
    data: dict[str, object] = {"time_s": t, "stance_pair": pair}
    for ax, (p0, v0) in zip("xyz", ((0.0, 0.2), (0.0, 0.0), (0.5, 0.0))):
        data[f"p_{ax}"] = p0 + v0 * t + rng.normal(0, 1e-3, n)
        data[f"v_{ax}"] = v0 + rng.normal(0, 1e-2, n)
    for name in ("roll_rad", "pitch_rad", "yaw_rad"):
        data[name] = rng.normal(0, 1e-2, n)
    for ax in "xyz":
        data[f"w_{ax}"] = rng.normal(0, 1e-2, n)
    for c, val in zip(("px", "py", "pz", "vx", "vy", "vz"), (0.2 * t, 0 * t, 0.5 + 0 * t, 0.2 + 0 * t, 0 * t, 0 * t)):
        data[f"xr_{c}"] = val
        data[f"xw_{c}"] = val + rng.normal(0, 1e-3, n)
    for ax in "xyz":
        data[f"a_{ax}"] = rng.normal(0, 0.1, n)
    stance_legs = {0: (0, 3), 1: (1, 2)}
    for i, leg in enumerate(LEG_NAMES):
        on = np.array([i in stance_legs[int(p)] for p in pair])
        uz = np.where(on, 21.1 + rng.normal(0, 1, n), 0.0)
        data[f"grf_{leg}_x"] = np.where(on, rng.normal(0, 3, n), 0.0)
        data[f"grf_{leg}_y"] = np.where(on, rng.normal(0, 2, n), 0.0)
        data[f"grf_{leg}_z"] = uz
    hips = {"FR": (0.2, -0.1), "FL": (0.2, 0.1), "HR": (-0.2, -0.1), "HL": (-0.2, 0.1)}
    for i, leg in enumerate(LEG_NAMES):
        on = np.array([i in stance_legs[int(p)] for p in pair])
        data[f"foot_{leg}_x"] = data["p_x"] + hips[leg][0]
        data[f"foot_{leg}_y"] = data["p_y"] + hips[leg][1]
        data[f"foot_{leg}_z"] = np.where(on, -data[f"grf_{leg}_z"] / 8000.0, 0.05)
    for i in (1, 2):
        for ax in "xyz":
            data[f"grf_pred_{i}_{ax}"] = rng.normal(0, 1, n)
    for k in range(10):
        data[f"h_r_{k}"] = rng.normal(3, 2, n)
        data[f"h_w_{k}"] = rng.normal(4, 2, n)
    data["h_r_min"] = np.min([data[f"h_r_{k}"] for k in range(10)], axis=0)
    data["h_w_min"] = np.min([data[f"h_w_{k}"] for k in range(10)], axis=0)
    for at in ("w", "r"):  # the per-class minima: the paper's rows (faces 0-3, 5-8; u_min 4, 9), no bound, no workspace
        data[f"h_{at}_min_friction"] = np.min([data[f"h_{at}_{k}"] for k in (0, 1, 2, 3, 5, 6, 7, 8)], axis=0)
        data[f"h_{at}_min_unilateral"] = np.minimum(data[f"h_{at}_4"], data[f"h_{at}_9"])
        data[f"h_{at}_min_force_bound"] = np.full(n, np.nan)
        data[f"h_{at}_min_workspace"] = np.full(n, np.nan)
    for i in (1, 2):
        data[f"friction_ratio_{i}"] = np.abs(rng.normal(0.1, 0.06, n))
        data[f"violation_{i}_N"] = np.maximum(0.0, rng.normal(-1, 1, n))
        data[f"slip_{i}_mps"] = np.abs(rng.normal(0, 1e-3, n))
    for i in (1, 2):
        data[f"sliding_{i}"] = rng.random(n) < 0.05
    for i in (1, 2):
        data[f"sliding_speed_{i}_mps"] = np.where(data[f"sliding_{i}"], data[f"slip_{i}_mps"], 0.0)
    for leg in LEG_NAMES:
        data[f"slid_{leg}_m"] = np.cumsum(np.abs(rng.normal(0, 1e-6, n)))
    for leg in LEG_NAMES:  # no draws: the columns after these keep their values
        data[f"leg_force_{leg}_N"] = data[f"grf_{leg}_z"]
        data[f"limits_{leg}"] = np.zeros(n, dtype=np.int8)
    data["event"] = np.where(t > 0.2, 0, -1)
    for ax in "xyz":
        data[f"push_{ax}_N"] = np.where((t > 0.2) & (t < 0.3), 10.0, 0.0)
    data["plant_mass_kg"] = np.full(n, 4.3)
    for i in (1, 2):
        data[f"mu_true_{i}"] = np.full(n, mu_s)
        data[f"patch_{i}"] = np.full(n, -1)
    data["mu_model"] = np.full(n, mu_s)
    for c in ("px", "py", "pz", "vx", "vy", "vz"):
        data[f"obs_{c}"] = data[f"{c[0]}_{c[1]}"]
    data["compute_ns"] = rng.integers(2_000, 40_000, n)
    data["solver_status"] = ["ok"] * n
    data["solver_iterations"] = rng.integers(0, 20, n)
    data["solver_time_us"] = np.full(n, np.nan)
    data["fallback"] = np.zeros(n, bool)
    frame = pd.DataFrame(data)[list(COLUMN_NAMES)]
    return frame.astype(DTYPES)


def synthetic_summary(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    out = {name: float(rng.uniform(0, 1)) for name in summary.METRIC_NAMES}
    out.update(fell=False, model_violation_steps=3, actual_violation_steps=5, fallbacks=0)
    return out


def report_inputs():
    """Synthetic inputs of a report: logs of three enforcers, a summary with a failed ``mpc`` row, a replayed
    timing and metadata, as ``(logs, summary frame, timing, metadata)``."""
    logs = {name: synthetic_log(300, seed=k) for k, name in enumerate(("none", "erg", "qp"))}
    table = ResultsTable()
    for k, name in enumerate(logs):
        table.update(name, synthetic_summary(k))
    table.update("mpc", None, status="failed", error="SolverError: infeasible at step 3")
    timing = replay_timing(synthetic_observations(60), {"erg": NoEnforcer, "none": NoEnforcer}, repetitions=1,
                           block_size=20)
    meta = collect_metadata(scenario_name="fake", scenario_text="[ground]\nmu_s = 0.2\n",
                            extra={"mu_s": 0.2, "command": "grfbench compare --scenario fake"})
    return logs, table.to_frame(), timing, meta
