"""What the shipped scenarios ask of the legs' actuators: ``python -m studies.actuator_peaks [SCENARIO ...]``.

Runs each scenario (default ``paper``, ``grippy``, ``sprint``) with each enforcer of :data:`ENFORCERS` on the HROM
without actuator limits and records, over the whole run (standing and walking), the peak axial compressive leg force
(``leg_force_<leg>_N``), the joint ranges reached (hip frontal and sagittal angles, leg length), the peak joint rates
and the peak joint accelerations ``|u_L|`` (every physics step: the shipped scenarios call the controller once per
physics step). Prints one table per scenario and the overall peaks, and the profile of
:data:`plant.params.HUSKY_ACTUATOR_PROFILE` made from them by :func:`profile_from` (docs/plant.md 2d; the output is
pasted there).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from typing import Sequence

import numpy as np

from bench.loop.buffers import X_ULEG, X_ULEG_END
from bench.loop.commands import command_check
from bench.loop.enforcers import resolve_enforcer
from bench.loop.log import build_log
from bench.loop.plan import plan_run
from bench.loop.run import drive
from bench.scenario import load_scenario
from plant.state import N_LEGS, Q_LEGS, QD_LEGS

SCENARIOS = ("paper", "grippy", "sprint")
ENFORCERS = ("none", "erg", "qp")
FORCE_MARGIN = 1.5
"""The profile's leg force, rate and acceleration limits: this multiple of the measured peak."""
RANGE_MARGIN = 0.25
"""The profile's joint ranges: the measured range widened by this fraction of its span on each side."""
KINDS = ("hip_frontal", "hip_sagittal", "leg")


def measure(scenario: str, enforcer: str) -> dict[str, float]:
    """The peaks of one run: ``leg_force_N``, per joint kind ``KIND_min``, ``KIND_max`` (range), ``KIND_rate``,
    ``KIND_accel`` (largest absolute value)."""
    sc = load_scenario(scenario)
    enf, label = resolve_enforcer(enforcer, None)
    plan = plan_run(sc)
    q, qd, u = [], [], []
    inner = plan.plant.step
    u_leg = plan.ctx[X_ULEG:X_ULEG_END]  # the last physics step's u_L

    def recording_step(x, cs, a, row, ctx, logf, obs_next):
        out = inner(x, cs, a, row, ctx, logf, obs_next)
        q.append(x[Q_LEGS].copy())
        qd.append(x[QD_LEGS].copy())
        u.append(u_leg.copy())
        return out

    plan = replace(plan, plant=replace(plan.plant, step=recording_step))
    outcome = drive(plan, enf, False, command_check(enf, label))
    log = build_log(plan, outcome.n_rows)
    q, qd, u = (np.reshape(v, (-1, 3, N_LEGS)) for v in (q, qd, u))
    out = {"leg_force_N": float(np.nanmax(log[[c for c in log.columns if c.startswith("leg_force_")]].to_numpy()))}
    for k, kind in enumerate(KINDS):
        out[f"{kind}_min"] = float(q[:, k].min())
        out[f"{kind}_max"] = float(q[:, k].max())
        out[f"{kind}_rate"] = float(np.abs(qd[:, k]).max())
        out[f"{kind}_accel"] = float(np.abs(u[:, k]).max())
    out["fell"] = float(outcome.fell)
    return out


def overall(rows: Sequence[dict[str, float]]) -> dict[str, float]:
    """The peaks over several runs (minimum of the ``_min`` entries, maximum of the others)."""
    keys = [k for k in rows[0] if k != "fell"]
    return {k: (min if k.endswith("_min") else max)(r[k] for r in rows) for k in keys}


def _up(value: float) -> float:
    """``value`` rounded up to two significant figures."""
    if value <= 0.0:
        return value
    scale = 10.0 ** (math.floor(math.log10(value)) - 1)
    return round(math.ceil(value / scale - 1e-9) * scale, 12)


def _outward(lo: float, hi: float) -> tuple[float, float]:
    """The range ``[lo, hi]`` widened by :data:`RANGE_MARGIN` of its span each side, to 0.01 outward."""
    span = hi - lo
    return math.floor((lo - RANGE_MARGIN * span) * 100.0) / 100.0, math.ceil((hi + RANGE_MARGIN * span) * 100.0) / 100.0


def profile_from(peaks: dict[str, float]) -> dict:
    """The :class:`plant.params.ActuatorParams` fields of the profile: force, rates and accelerations at
    :data:`FORCE_MARGIN` times the peaks (the hips' the larger of the two hip kinds'), the ranges widened by
    :data:`RANGE_MARGIN`; two significant figures, rounded away from the peaks."""
    return {
        "leg_force_max_N": _up(FORCE_MARGIN * peaks["leg_force_N"]),
        "leg_length_m": _outward(peaks["leg_min"], peaks["leg_max"]),
        "hip_frontal_rad": _outward(peaks["hip_frontal_min"], peaks["hip_frontal_max"]),
        "hip_sagittal_rad": _outward(peaks["hip_sagittal_min"], peaks["hip_sagittal_max"]),
        "hip_rate_max_radps": _up(FORCE_MARGIN * max(peaks["hip_frontal_rate"], peaks["hip_sagittal_rate"])),
        "leg_rate_max_mps": _up(FORCE_MARGIN * peaks["leg_rate"]),
        "hip_accel_max_radps2": _up(FORCE_MARGIN * max(peaks["hip_frontal_accel"], peaks["hip_sagittal_accel"])),
        "leg_accel_max_mps2": _up(FORCE_MARGIN * peaks["leg_accel"]),
    }


def _table(title: str, rows: dict[str, dict[str, float]]) -> str:
    keys = [k for k in next(iter(rows.values())) if k != "fell"]
    lines = [f"{title}", "| quantity | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    lines += [f"| {k} | " + " | ".join(f"{r[k]:.4g}" for r in rows.values()) + " |" for k in keys]
    lines.append("| fell | " + " | ".join(str(bool(r.get("fell", 0.0))) for r in rows.values()) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure, print the tables, the overall peaks and the profile."""
    parser = argparse.ArgumentParser(prog="python -m studies.actuator_peaks", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--enforcers", nargs="+", default=list(ENFORCERS))
    args = parser.parse_args(argv)
    runs = []
    for scenario in args.scenarios:
        rows = {enf: measure(scenario, enf) for enf in args.enforcers}
        runs.extend(rows.values())
        print(_table(f"\n{scenario} (whole run, no actuator limits)", rows))
    peaks = overall(runs)
    print(_table("\noverall peaks", {"all runs": peaks}))
    print(f"\nprofile (x{FORCE_MARGIN} the peaks, ranges widened by {RANGE_MARGIN:.0%} of their span each side):")
    for key, value in profile_from(peaks).items():
        print(f"    {key} = {value}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
