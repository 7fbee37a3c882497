"""Closed-loop acceptance (issue 3): grippy walks, the paper run is recorded, each stabiliser matters,
the physics step is converged. The ablation and convergence runs are marked slow (``-m slow``)."""

from __future__ import annotations

import numpy as np
import pytest

import bench
from tests.support.acceptance import DRIFT_M, SPEED_TOL, TILT_DEG, acceptance, meets


@pytest.fixture(scope="module")
def grippy():
    return bench.run("grippy", "none")


def test_grippy_with_none_meets_the_acceptance_bounds(grippy):
    fig = acceptance(grippy)
    assert not fig["fell"], grippy.summary["fell_reason"]
    assert fig["speed_error"] < SPEED_TOL, fig
    assert fig["max_roll_deg"] < TILT_DEG and fig["max_pitch_deg"] < TILT_DEG, fig
    assert fig["max_drift_m"] < DRIFT_M, fig
    # it walked all 20 steps
    assert grippy.log["time_s"].iloc[-1] == pytest.approx(grippy.scenario.duration_s - grippy.scenario.control_dt_s)
    assert (grippy.log["p_z"] > 0.45).all()


def test_paper_with_none_is_recorded_to_the_end_or_the_fall():
    result = bench.run("paper", "none")
    log = result.log
    s = result.summary
    expected_rows = round(result.scenario.duration_s / result.scenario.control_dt_s)
    if s["fell"]:
        assert len(log) < expected_rows and s["fell_reason"]
    else:
        assert len(log) == expected_rows
    walk = log[log["stance_pair"] >= 0]
    # start of walking: the friction demand of the target (model, h_r) and of the actual GRF
    first = walk[walk["time_s"] < result.scenario.gait.stand_time_s + result.scenario.gait.step_time_s]
    assert np.isfinite(first["h_r_min"]).all()
    assert np.isfinite(first[["friction_ratio_1", "friction_ratio_2"]].to_numpy()[5:]).all()
    # documented outcome (docs/gait.md): the shared controller walks the paper run with none
    assert not s["fell"], s["fell_reason"]


# ---------------------------------------------------------------- each stabiliser matters
STABILISERS = {
    "attitude reference through the stance feet": {"gait.attitude_control": False},
    "neutral-point placement": {"gait.neutral_point": False},
    "placement velocity feedback": {"gait.placement_velocity_feedback": False},
    "touchdown velocity fix": {"gait.touchdown_velocity_fix": False},
    "neutral point (the paper's fixed 0.08 m offset instead)": {"gait.neutral_point": False,
                                                                "gait.swing_offset_x_m": 0.08},
}


@pytest.mark.slow
@pytest.mark.parametrize("label", list(STABILISERS))
def test_each_stabiliser_matters(label):
    result = bench.run("grippy", "none", **STABILISERS[label])
    fig = acceptance(result)
    assert not meets(fig), f"grippy still meets the bounds without the {label}: {fig}"


@pytest.mark.slow
def test_soft_touchdown_matters():
    """A swing curve ending 2.5 mm below the surface makes the feet strike: the body bounces up."""
    result = bench.run("grippy", "none", **{"gait.touchdown_depth_m": 0.0025})
    assert result.log["p_z"].max() > 0.55


# ---------------------------------------------------------------- convergence in the physics step
CONVERGED_METRICS = ("distance_m", "mean_speed_mps", "speed_rmse_mps", "scuff_distance_m", "friction_ratio_max")


@pytest.mark.slow
def test_halving_the_physics_step_changes_grippy_by_less_than_5_percent(grippy):
    """Halving the physics step (the enforcer period kept at 1e-4 s) leaves grippy's figures within 5 %.

    Except the touchdown transient, which the shared controller (run at the physics rate) resolves to
    first order: on grippy every sliding row lies within 2 ms of a touchdown, and dt = 1e-4 s books
    0.96 mm of sliding and 343 friction-limit rows against 0.56 mm / 198 rows at 5e-5 s and 0.44 mm /
    181 rows at 2.5e-5 s (docs/plant.md 2b). Those are held to what was measured.
    """
    half = bench.run("grippy", "none", **{"run.physics_dt_s": 5e-5, "run.control_period_steps": 2})
    a, b = grippy.summary, half.summary
    assert a["fell"] == b["fell"] is False
    for key in CONVERGED_METRICS:
        assert abs(b[key] - a[key]) <= 0.05 * abs(a[key]), (key, a[key], b[key])
    assert a["model_violation_steps"] == b["model_violation_steps"]
    assert abs(b["sliding_distance_m"] - a["sliding_distance_m"]) <= 5e-4  # 0.40 mm measured
    assert b["sliding_distance_m"] <= a["sliding_distance_m"]  # converging from above
    assert abs(b["friction_limit_steps"] - a["friction_limit_steps"]) <= 0.5 * a["friction_limit_steps"]
    assert abs(b["actual_violation_steps"] - a["actual_violation_steps"]) <= 0.15 * a["actual_violation_steps"]
    fa, fb = acceptance(grippy), acceptance(half)
    for key in ("max_roll_deg", "max_pitch_deg", "max_drift_m"):
        assert abs(fb[key] - fa[key]) <= 0.05 * fa[key], (key, fa[key], fb[key])


# ---------------------------------------------------------------- figures for docs/gait.md
def _figure_line(label: str, result) -> str:
    fig, s = acceptance(result), result.summary
    return (f"{label}: fell={s['fell']} {s['fell_reason'] or ''} mean_speed={s['mean_speed_mps']:.4f} m/s "
            f"({100 * fig['speed_error']:.1f} % off) roll={fig['max_roll_deg']:.2f} "
            f"pitch={fig['max_pitch_deg']:.2f} deg "
            f"drift={fig['max_drift_m']:.4f} m slip={s['slip_distance_m']:.4f} m "
            f"model_viol={s['model_violation_steps']} "
            f"actual_viol={s['actual_violation_steps']} (max {s['actual_violation_max_N']:.3f} N)")


def main() -> None:  # pragma: no cover - prints the figures quoted in docs/gait.md
    """``python tests/bench/loop/test_walking.py``: acceptance, paper run, ablations, convergence, loop speed."""
    import statistics

    grippy_run = bench.run("grippy", "none")
    print(_figure_line("grippy none", grippy_run))
    paper_run = bench.run("paper", "none")
    print(_figure_line("paper none", paper_run))
    for name, r in (("grippy", grippy_run), ("paper", paper_run)):
        w = r.log[r.log["stance_pair"] >= 0]
        T, t0, mu = r.scenario.gait.step_time_s, r.scenario.gait.stand_time_s, r.scenario.ground.mu_s
        ratio = np.fmax(w["friction_ratio_1"], w["friction_ratio_2"])
        settled = ((w["time_s"] - t0) % T) > 0.02
        first = w["time_s"] < t0 + T
        viol = np.fmax(w["violation_1_N"], w["violation_2_N"]) > 1e-4
        print(f"{name}: min h_r_min {w['h_r_min'].min():.3f} N (first step {w.loc[first, 'h_r_min'].min():.3f} N); "
              f"actual friction ratio max {ratio.max():.4f} (first step {ratio[first].max():.4f}, "
              f"> 20 ms after a switch {ratio[settled].max():.4f}), rows above mu_s={mu}: {int((ratio > mu).sum())}; "
              f"violation rows {int(viol.sum())}, of which > 20 ms after a switch {int((viol & settled).sum())}")
    for label, ov in STABILISERS.items():
        print(_figure_line(f"grippy without the {label}", bench.run("grippy", "none", **ov)))
    print(_figure_line("grippy, touchdown 2.5 mm deep",
                       bench.run("grippy", "none", **{"gait.touchdown_depth_m": 0.0025})))
    half = bench.run("grippy", "none", **{"run.physics_dt_s": 5e-5, "run.control_period_steps": 2})
    for key in CONVERGED_METRICS + ("sliding_distance_m", "friction_limit_steps", "slip_distance_m"):
        a, b = grippy_run.summary[key], half.summary[key]
        print(f"dt 1e-4 -> 5e-5: {key} {a:.6g} -> {b:.6g} ({100 * (b - a) / a:+.2f} %)")
    sps = [bench.run("paper", "none").summary["loop_steps_per_s"] for _ in range(7)]
    print(f"paper none loop: median {statistics.median(sps):.0f} physics steps/s "
          f"(min {min(sps):.0f}, max {max(sps):.0f})")


if __name__ == "__main__":  # pragma: no cover
    main()
