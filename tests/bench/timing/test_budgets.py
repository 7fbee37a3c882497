"""Timing budgets (bench/timing/budgets.toml) on replayed observations, and the budget file loader.

The default run checks the ``fast`` tier (a small replay, generous limits: a few seconds);
``pytest -m slow`` checks the ``strict`` tier (thousands of interleaved calls per enforcer).
A failing budget fails the test with a table of measured vs budget.
"""

from __future__ import annotations

import math

import pytest

import governors
from bench.timing import budgets
from bench.timing.replay import replay_timing, subsample, synthetic_observations, timing_table
from plant.exceptions import InputError


# --------------------------------------------------------------- the loader
def test_default_budgets_file_loads_with_both_tiers():
    b = budgets.load_budgets()
    assert {"fast", "strict"} <= set(b.tiers)
    strict = b.tier("strict")
    assert strict.observations * strict.repetitions >= 1000  # thousands of calls per enforcer
    ratio = [r for r in strict.ratios if (r.numerator, r.denominator) == ("erg", "qp")]
    assert ratio and ratio[0].max_ratio <= 0.2 + 1e-12 and ratio[0].quantity == "median"
    for tier in b.tiers.values():
        for limits in tier.limits.values():
            assert set(limits) <= {"median_us", "p99_us"}
    with pytest.raises(InputError, match="tier"):
        b.tier("nonexistent")


@pytest.mark.parametrize(
    "text, key",
    [
        ('[fast]\nobservations = 0\n', "fast.observations"),
        ('[fast]\nspeed = 1\n', "fast.speed"),
        ('[fast.limits.erg]\nmedian_us = -1\n', "fast.limits.erg.median_us"),
        ('[fast.limits.erg]\nmean_us = 1\n', "fast.limits.erg.mean_us"),
        ('[[fast.ratios]]\nnumerator = "erg"\ndenominator = "qp"\nquantity = "mean"\nmax = 0.2\n', "quantity"),
        ('[[fast.ratios]]\nnumerator = "erg"\ndenominator = "qp"\n', "max"),
        ("[fast\n", "valid TOML"),
    ],
)
def test_bad_budget_files_name_the_file_and_key(tmp_path, text, key):
    path = tmp_path / "budgets.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        budgets.load_budgets(path)
    assert str(path) in str(info.value) and key in str(info.value)


def test_missing_budget_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="budgets file"):
        budgets.load_budgets(tmp_path / "nope.toml")


# ----------------------------------------------------------------- checks
def _tier(tmp_path, text):
    path = tmp_path / "b.toml"
    path.write_text(text)
    return budgets.load_budgets(path).tier("t")


def test_checks_pass_fail_and_skip_from_a_known_table(tmp_path):
    tier = _tier(
        tmp_path,
        """
[t.limits.erg]
median_us = 5.0
p99_us = 8.0
[t.limits.qp]
median_us = 10.0
[t.limits.mpc]
median_us = 1.0
[[t.ratios]]
numerator = "erg"
denominator = "qp"
quantity = "median"
max = 0.2
[[t.ratios]]
numerator = "erg"
denominator = "mpc"
max = 0.5
""",
    )
    table = timing_table({"erg": [4000] * 98 + [9000] * 2, "qp": [30000] * 100}, reference="erg")
    checks = {c.what: c for c in budgets.check_budgets(table, tier)}
    assert checks["erg median"].status == "ok" and checks["erg median"].measured == pytest.approx(4.0)
    assert checks["erg p99"].status == "FAIL"  # p99 of 98 x 4 us and 2 x 9 us is 9 us > 8
    assert checks["qp median"].status == "FAIL" and checks["qp median"].measured == pytest.approx(30.0)
    assert checks["mpc median"].status == "skipped"
    assert checks["erg/qp median"].measured == pytest.approx(4.0 / 30.0) and checks["erg/qp median"].status == "ok"
    assert checks["erg/mpc median"].status == "skipped"
    text = budgets.format_checks(list(checks.values()))
    assert "qp median" in text and "30 us" in text and "<= 10 us" in text and "FAIL" in text
    assert [c.what for c in budgets.failures(list(checks.values()))] == ["erg p99", "qp median"]


def test_an_enforcer_that_failed_in_the_replay_fails_its_budget(tmp_path):
    tier = _tier(tmp_path, "[t.limits.qp]\nmedian_us = 10.0\n")
    table = timing_table({"qp": [1000]}, errors={"qp": "SolverError: x"})
    (check,) = budgets.check_budgets(table, tier)
    assert check.status == "FAIL" and "SolverError" in check.note and math.isnan(check.measured)


# ----------------------------------------------------- the budgets themselves
def _observations(n: int):
    """Replayed observations: a recorded run of the budgets' scenario when the harness is there."""
    try:
        import bench
        from bench.timing.replay import record_observations

        if not hasattr(bench, "run"):
            raise ImportError
        return subsample(record_observations(budgets.load_budgets().scenario, "erg"), n), "recorded"
    except ImportError:
        return synthetic_observations(n), "synthetic"


_RECORDED: dict = {}


def _measure(tier_name: str):
    b = budgets.load_budgets()
    tier = b.tier(tier_name)
    if "obs" not in _RECORDED:
        _RECORDED["obs"] = _observations(max(t.observations for t in b.tiers.values()))
    obs_all, source = _RECORDED["obs"]
    obs = subsample(obs_all, tier.observations)
    names = [n for n in tier.enforcers if n in governors.available()]
    result = replay_timing(
        obs,
        {n: (lambda n=n: governors.make(n)) for n in names},
        repetitions=tier.repetitions,
        block_size=tier.block_size,
        reference="erg",
    )
    checks = budgets.check_budgets(result.table(), tier)
    title = (f"timing budgets, tier {tier.name}: {len(obs)} {source} observations x {tier.repetitions} repetitions, "
             "interleaved")
    return checks, budgets.format_checks(checks, title)


def test_fast_budgets_hold():
    checks, text = _measure("fast")
    print(text)
    if budgets.failures(checks):
        pytest.fail("\n" + text, pytrace=False)


@pytest.mark.slow
def test_strict_budgets_hold():
    checks, text = _measure("strict")
    print(text)
    if budgets.failures(checks):
        pytest.fail("\n" + text, pytrace=False)


# ------------------------------------------------------ the kernel budgets
def _available(label: str) -> bool:
    name, _, solver = label.partition(":")
    return name in governors.available() and (not solver or solver in governors.solvers(name))


def _measure_kernel(tier_name: str):
    """The kernel tier: the compiled steps in a compiled loop on the same replayed observations."""
    from bench.runs import kernel as embedded
    from bench.timing import kernel_layers as kernel_timing
    from bench.timing import kernel_loops as kernels

    b = budgets.load_budgets()
    tier = b.tier(tier_name)
    assert tier.layer == "kernel"
    if "obs" not in _RECORDED:
        _RECORDED["obs"] = _observations(max(t.observations for t in b.tiers.values()))
    obs_all, source = _RECORDED["obs"]
    obs = subsample(obs_all, tier.observations)
    arrays = kernels.pack_observations(obs)
    names = [n for n in tier.enforcers if _available(n)]
    built = kernel_timing.build_kernels({n: (lambda n=n: governors.make(n)) for n in names}, arrays, obs[0])
    samples = kernel_timing.kernel_replay(built, arrays.n, repetitions=tier.repetitions, block_size=tier.block_size)
    et = kernel_timing.EmbeddedTiming(labels=tuple(names), kernel=samples, split={}, python_call_ns={}, run_kernel={},
                                      run_python={})
    checks = budgets.check_budgets(embedded.kernel_budget_table(et), tier)
    title = (f"kernel budgets, tier {tier.name}: {len(obs)} {source} observations x {tier.repetitions} repetitions, "
             f"compiled steps in a compiled loop, interleaved")
    return checks, budgets.format_checks(checks, title)


def test_the_budget_tiers_say_which_layer_they_time(tmp_path):
    b = budgets.load_budgets()
    assert b.tier("fast").layer == b.tier("strict").layer == "call"
    assert b.tier("kernel_fast").layer == b.tier("kernel_strict").layer == "kernel"
    with pytest.raises(InputError, match="layer"):
        _tier(tmp_path, '[t]\nlayer = "wall"\n')


def _kernel_budgets_hold(tier_name: str, require_all: bool = False) -> None:
    """Measure the kernel tier; on a failure measure it once more (a preemption on the shared host moves a
    median of a few hundred ns) and fail only if the second measurement fails too. The medians and ratios are
    of one process and one interleaved replay, so a load change moves numerator and denominator together."""
    checks, text = _measure_kernel(tier_name)
    print(text)
    if require_all:
        assert all(c.status != "skipped" for c in checks)
    if not budgets.failures(checks):
        return
    again, text_again = _measure_kernel(tier_name)
    print(text_again)
    if budgets.failures(again):
        pytest.fail("\n" + text + "\nmeasured again:\n" + text_again, pytrace=False)


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_fast_kernel_budgets_hold():
    _kernel_budgets_hold("kernel_fast", require_all=True)


@pytest.mark.slow
def test_strict_kernel_budgets_hold():
    _kernel_budgets_hold("kernel_strict")
