"""The contact-model study behind docs/plant.md section 2b: ``python -m studies.contact_study``.

Two tables, printed as Markdown (and written to ``--out`` as JSON with every run's summary):

1. **Validation.** The stick-slip plant at the scenario's dt (1e-4 s) against the paper's own
   regularised model driven to its limit (small ``v_eps``, dt small enough that halving both changes
   the figures by less than 10 %): distance, mean speed and sliding (stick-slip
   ``sliding_distance_m`` against the regularised model's ``slip_distance_m`` and
   ``sliding_distance_m``), on ``paper`` and ``slippery`` with ``none`` and on ``slippery`` with
   ``erg_recover`` and ``qp``.
2. **Sensitivity to k_t** (a parameter the paper does not have): the headline metrics at
   ``k_t`` x 0.1, 1, 10, 100 (``d_t`` critical for each, the default rule; the physics step halved
   where the stick mode needs it) on ``paper`` and ``slippery``.
3. **Loop speed**: ``paper`` / ``none`` with either friction law, runs interleaved in one process.

Every run keeps the enforcer at the scenario's control period (1e-4 s): a finer physics step uses
``control_period_steps`` > 1. Nothing imports this module.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from bench.loop.run import run
from plant.params import GroundParams

VALIDATION_CASES = (("paper", "none"), ("slippery", "none"), ("slippery", "erg_recover"), ("slippery", "qp"))
#: The regularised model toward its limit: (v_eps [m/s], physics dt [s]); dt = v_eps / 100 keeps RK4 stable.
LIMIT_LADDER = ((1e-3, 1e-5), (5e-4, 5e-6), (2.5e-4, 2.5e-6))
#: The dt check at the ladder's middle width: the same v_eps at half its dt.
DT_CHECK = (5e-4, 2.5e-6)
K_T_FACTORS = (0.1, 1.0, 10.0, 100.0)
SENSITIVITY_CASES = (("paper", "none"), ("slippery", "none"), ("slippery", "erg_recover"), ("slippery", "qp"))
HEADLINE = ("fell", "distance_m", "mean_speed_mps", "sliding_distance_m", "friction_limit_steps",
            "model_violation_steps", "speed_rmse_mps", "slip_distance_m", "scuff_distance_m")

_CONTROL_DT_S = 1e-4


def _regularised(v_eps: float, dt: float) -> dict:
    steps = int(round(_CONTROL_DT_S / dt))
    return {"ground.model": "regularised", "ground.v_eps": v_eps, "run.physics_dt_s": dt,
            "run.control_period_steps": steps}


def _timed(scenario: str, enforcer: str, overrides: dict) -> dict:
    t0 = time.perf_counter()
    summary = dict(run(scenario, enforcer, **overrides).summary)
    summary["wall_s"] = time.perf_counter() - t0
    summary["overrides"] = overrides
    return summary


def _stable(overrides: dict, scenario: str) -> dict:
    """``overrides`` plus, where the stick mode needs it, a physics step halved until RK4 has a margin of 1.4."""
    from bench.scenario import load_scenario
    from plant.hrom import HROM

    sc = load_scenario(scenario).with_overrides(overrides)
    dt_max = HROM(sc.husky, sc.ground, backend="reference").max_stable_dt()
    dt, steps = _CONTROL_DT_S, 1
    while dt > dt_max / 1.4:
        dt, steps = dt / 2.0, steps * 2
    return dict(overrides) if steps == 1 else {**overrides, "run.physics_dt_s": dt, "run.control_period_steps": steps}


def validation() -> list[dict]:
    """Stick-slip at dt = 1e-4 s and the regularised model on :data:`LIMIT_LADDER`, per case."""
    rows = []
    for scenario, enforcer in VALIDATION_CASES:
        row = {"scenario": scenario, "enforcer": enforcer, "stick_slip": _timed(scenario, enforcer, {})}
        row["limit"] = [_timed(scenario, enforcer, _regularised(v, dt)) for v, dt in LIMIT_LADDER]
        row["dt_check"] = _timed(scenario, enforcer, _regularised(*DT_CHECK))
        rows.append(row)
    return rows


def sensitivity() -> list[dict]:
    """Headline metrics at ``k_t`` = default x :data:`K_T_FACTORS`, per case."""
    k_t0 = GroundParams().k_t
    rows = []
    for scenario, enforcer in SENSITIVITY_CASES:
        for factor in K_T_FACTORS:
            summary = _timed(scenario, enforcer, _stable({"ground.k_t": k_t0 * factor}, scenario))
            rows.append({"scenario": scenario, "enforcer": enforcer, "k_t_factor": factor, "summary": summary})
    return rows


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b else ("1" if a == b else "inf")


def validation_table(rows: list[dict]) -> str:
    """Markdown: stick-slip against the regularised ladder, its v_eps -> 0 extrapolation and its dt check.

    The regularised model's foot motion is creep (proportional to ``v_eps``) plus the sliding of the
    limit model, so its sliding figures are extrapolated linearly to ``v_eps = 0`` from the two
    finest widths (``2 S(v) - S(2 v)``); distances and speeds are taken at the finest width.
    """
    (v0, _), (v1, _), (v2, d2) = LIMIT_LADDER
    lines = [
        f"| case | metric | stick-slip, dt 1e-4 | regularised v_eps {v0:g} / {v1:g} / {v2:g} | halving v_eps "
        f"{v1:g} -> {v2:g} | halving dt at v_eps {DT_CHECK[0]:g} | limit (v_eps -> 0) | stick-slip / limit |",
        "|:--|:--|--:|--:|--:|--:|--:|--:|",
    ]
    for row in rows:
        ss, ladder, check = row["stick_slip"], row["limit"], row["dt_check"]
        case = f"{row['scenario']} / {row['enforcer']}"
        pairs = (("distance [m]", "distance_m", "distance_m", False),
                 ("mean speed [m/s]", "mean_speed_mps", "mean_speed_mps", False),
                 ("sliding [mm] vs slip_distance", "sliding_distance_m", "slip_distance_m", True),
                 ("sliding [mm] vs sliding_distance", "sliding_distance_m", "sliding_distance_m", True))
        for label, key_ss, key_lim, extrapolate in pairs:
            scale = 1e3 if "mm" in label else 1.0
            values = [lim[key_lim] * scale for lim in ladder]
            a = ss[key_ss] * scale
            limit = 2.0 * values[2] - values[1] if extrapolate else values[2]
            halving = f"{(values[2] - values[1]) / values[1]:+.1%}" if values[1] else "n/a"
            middle, finer_dt = values[1], check[key_lim] * scale
            dt_change = f"{(finer_dt - middle) / middle:+.1%}" if middle else "n/a"
            lines.append(f"| {case} | {label} | {a:.4g} | " + " / ".join(f"{v:.4g}" for v in values)
                         + f" | {halving} | {dt_change} | {limit:.4g} | {_ratio(a, limit)} |")
    times = ", ".join(f"{r['scenario']}/{r['enforcer']} {r['stick_slip']['wall_s']:.1f} s vs "
                      + " / ".join(f"{lim['wall_s']:.1f}" for lim in r["limit"]) + " s" for r in rows)
    return "\n".join(lines) + f"\n\nWall time (stick-slip vs the regularised ladder): {times}.\n"


def sensitivity_table(rows: list[dict]) -> str:
    """Markdown: the headline metrics per k_t factor."""
    head = ("fell", "sliding_distance_m", "friction_limit_steps", "model_violation_steps", "distance_m",
            "speed_rmse_mps", "slip_distance_m")
    lines = ["| case | k_t [N/m] | d_t [N s/m] | dt [s] | " + " | ".join(head) + " |",
             "|:--|--:|--:|--:|" + "--:|" * len(head)]
    k_t0 = GroundParams().k_t
    for row in rows:
        k_t = k_t0 * row["k_t_factor"]
        d_t = GroundParams(k_t=k_t).d_t
        s = row["summary"]
        cells = []
        for key in head:
            value = s[key]
            cells.append(("yes" if value else "no") if key == "fell"
                         else (f"{value:d}" if isinstance(value, int) else f"{value:.4g}"))
        dt = s["overrides"].get("run.physics_dt_s", _CONTROL_DT_S)
        lines.append(f"| {row['scenario']} / {row['enforcer']} | {k_t:g} | {d_t:.1f} | {dt:g} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def loop_speed(repetitions: int = 7) -> dict:
    """``paper`` / ``none`` loop speed [physics steps/s] of both friction laws, runs interleaved."""
    laws = {"stick_slip": {}, "regularised": {"ground.model": "regularised"}}
    speeds: dict[str, list[float]] = {name: [] for name in laws}
    for _ in range(repetitions):
        for name, overrides in laws.items():
            speeds[name].append(run("paper", "none", **overrides).summary["loop_steps_per_s"])
    return speeds


def speed_table(speeds: dict) -> str:
    """Markdown: median, min and max loop speed per law and the median ratio."""
    import statistics

    lines = ["| friction law | median [physics steps/s] | min | max | runs |", "|:--|--:|--:|--:|--:|"]
    for name, values in speeds.items():
        lines.append(f"| {name} | {statistics.median(values):.0f} | {min(values):.0f} | {max(values):.0f} "
                     f"| {len(values)} |")
    ratio = statistics.median(speeds["stick_slip"]) / statistics.median(speeds["regularised"])
    return "\n".join(lines) + f"\n\nstick_slip / regularised median: {ratio:.3f}\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.contact_study", description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("validation", "sensitivity", "speed"), help="run one table only")
    parser.add_argument("--out", type=Path, help="also write every run's summary as JSON here")
    args = parser.parse_args(argv)
    results: dict = {}
    if args.only in (None, "validation"):
        results["validation"] = validation()
        print(validation_table(results["validation"]))
    if args.only in (None, "sensitivity"):
        results["sensitivity"] = sensitivity()
        print(sensitivity_table(results["sensitivity"]))
    if args.only in (None, "speed"):
        results["speed"] = loop_speed()
        print(speed_table(results["speed"]))
    if args.out is not None:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(results, indent=1, default=float))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
