"""grfbench scale's mixed axis (bench/timing/scaling.py): 12/20/36 rows of three kinds with ``F_max`` from the data,
the pyramid axis unchanged (10/18/34 rows, the bound off), the ratio table from same-run medians, the checks of the
bound rows, and the command end to end."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from bench.cli import main as cli
from bench.report.scaling import mixed_headline, scaling_markdown
from bench.timing import scaling
from bench.timing.replay import subsample, synthetic_observations
from governors import tip
from governors.base import NO_HIPS
from plant.exceptions import InputError

MU_S = 0.3


def _hips(o):
    """Hips 0.3 m above the feet, drawn towards the CoM (legs not vertical)."""
    h = np.array(o.stance_feet, dtype=float)
    h[:, 2] += 0.3
    h[:, 0:2] = 0.7 * h[:, 0:2] + 0.3 * np.asarray(o.x_p[0:2])
    return h


PLAIN = synthetic_observations(120, mu_s=MU_S)
OBS = [dataclasses.replace(o, stance_hips=_hips(o), force_max_N=1e9) for o in PLAIN]


def test_the_mixed_axis_has_12_20_36_rows_of_three_kinds() -> None:
    f_max = scaling.bound_force(OBS)
    for n, rows in zip(scaling.MIXED_FACES, (12, 20, 36)):
        obs = scaling.with_mixed_rows(OBS, n, MU_S, f_max)
        o = obs[0]
        assert o.force_max_N == f_max and o.row_classes == ("friction", "unilateral", "force_bound")
        assert tip.n_rows(o.friction_faces, o.n_bound_rows) == rows
        np.testing.assert_array_equal(o.stance_hips, OBS[0].stance_hips)
        assert o.mu_s == MU_S


def test_the_pyramid_axis_sees_exactly_the_paper_rows() -> None:
    obs = scaling.without_bound(OBS)
    assert all(o.force_max_N == math.inf and o.stance_hips is NO_HIPS for o in obs)
    assert [tip.n_rows(p[0].friction_faces, p[0].n_bound_rows) for p in
            (scaling.with_pyramid(obs, n, "outer", MU_S) for n in tip.PYRAMID_FACE_COUNTS)] == [10, 18, 34]
    np.testing.assert_array_equal(obs[5].x_p, OBS[5].x_p)


def test_f_max_is_the_median_of_the_targets_largest_axial_force() -> None:
    f_max = scaling.bound_force(OBS)
    axial = np.nanmax(scaling.axial_forces(OBS, scaling.target_forces(OBS)), axis=1)
    assert f_max == pytest.approx(np.median(axial), abs=1e-3)
    beyond = np.count_nonzero(axial > f_max)
    assert 0 < beyond < len(OBS)  # binds on part of the steps
    u = np.array([[0.0, 0.0, 10.0], [3.0, 0.0, 4.0]])
    o = dataclasses.replace(OBS[0], stance_feet=np.zeros((2, 3)), stance_hips=np.array([[0, 0, 1.0], [0, 0, 1.0]]))
    np.testing.assert_allclose(scaling.axial_forces([o], u[None]), [[10.0, 4.0]])


def _fake_timing():
    rows = []
    for label, base in (("erg", 0.2), ("qp:gi_numba", 1.0)):
        for layer, scale in (("kernel", 1.0), ("python call", 10.0)):
            for n, kind, r in ((4, "outer", 10), (4, "inner", 10), (16, "outer", 34)):
                rows.append({"axis": "pyramid", "faces": n, "pyramid": kind, "horizon": np.nan, "rows": r,
                             "enforcer": label, "layer": layer,
                             "median_us": base * scale * (1.0 if kind == "outer" else 5.0) * r / 10})
            for n, r in zip(scaling.MIXED_FACES, (12, 20, 36)):
                rows.append({"axis": "mixed", "faces": n, "pyramid": "outer", "horizon": np.nan, "rows": r,
                             "enforcer": label, "layer": layer, "median_us": base * scale * r / 8})
    return pd.DataFrame(rows)


def test_the_ratio_table_divides_by_the_same_enforcers_10_row_median() -> None:
    table = scaling.mixed_ratio_table(_fake_timing()).set_index(["enforcer", "layer"])
    assert list(table.reset_index().columns) == list(scaling.MIXED_RATIO_COLUMNS)
    erg = table.loc[("erg", "kernel")]
    assert erg["median_us_10"] == pytest.approx(0.2)  # the outer 4-face pyramid, not the inner one
    assert erg["median_us_36"] == pytest.approx(0.2 * 36 / 8)
    assert erg["ratio_36"] == pytest.approx(36 / 8 / 1.0)
    assert erg["ratio_12"] == pytest.approx(12 / 8)
    qp = table.loc[("qp:gi_numba", "python call")]
    assert qp["ratio_20"] == pytest.approx(20 / 8) and qp["median_us_10"] == pytest.approx(10.0)
    assert scaling.mixed_ratio_table(_fake_timing().query("axis == 'pyramid'")).empty
    result = scaling.ScaleResult(timing=_fake_timing(), fits=scaling.fit_exponents(_fake_timing()),
                                 consistency=pd.DataFrame(columns=["check", "faces", "pyramid", "enforcer", "value",
                                                                   "bound", "ok"]),
                                 errors={}, force_max_N=21.5)
    headline = mixed_headline(result)
    assert "36 mixed rows" in headline and "4.5 x" in headline and "21.5" in headline
    fits = result.fits.set_index(["axis", "enforcer", "layer"])
    assert fits.loc[("mixed", "erg", "kernel"), "exponent"] == pytest.approx(1.0)
    assert fits.loc[("mixed", "erg", "kernel"), "against"] == "rows"


def test_scale_times_the_mixed_axis_with_same_run_medians() -> None:
    """The real replay (the pass-through only: its loop compiles in seconds), both layers, every axis."""
    result = scaling.scale(OBS, ["none"], [], MU_S, max_observations=60, repetitions=1, horizons=(),
                           pyramids=((4, "outer"), (16, "outer")))
    assert not result.errors
    t = result.timing
    assert set(t.loc[t["axis"] == "pyramid", "rows"]) == {10, 34}
    assert set(t.loc[t["axis"] == "mixed", "rows"]) == {12, 20, 36}
    assert set(t.loc[t["axis"] == "mixed", "layer"]) == {"kernel", "python call"}
    assert result.force_max_N == scaling.bound_force(subsample(OBS, 60))
    table = result.mixed.set_index(["enforcer", "layer"])
    base = t[(t["axis"] == "pyramid") & (t["rows"] == 10)].set_index(["enforcer", "layer"])["median_us"]
    at36 = t[(t["axis"] == "mixed") & (t["rows"] == 36)].set_index(["enforcer", "layer"])["median_us"]
    for key in table.index:
        assert table.loc[key, "ratio_36"] == pytest.approx(at36[key] / base[key])
    target = result.consistency[result.consistency["check"] == "target steps beyond F_max"]
    assert len(target) == 1 and bool(target["ok"].iloc[0])
    text = scaling_markdown(result, {"command": "test", "timing_protocol": {}}, {})
    assert "## Mixed rows" in text and "36 mixed [us]" in text


def test_a_mixed_axis_without_hips_is_refused_and_skipped_by_default() -> None:
    with pytest.raises(InputError, match="hips"):
        scaling.scale(PLAIN, ["none"], [], MU_S, horizons=(), pyramids=(), mixed=(4,))
    result = scaling.scale(PLAIN[:20], ["none"], [], MU_S, repetitions=1, horizons=(), pyramids=((4, "outer"),))
    assert (result.timing["axis"] == "pyramid").all() and result.mixed.empty


@pytest.mark.slow  # records a run and compiles the ERG's and the MPC's loops with and without the bound
def test_a_small_scale_command_writes_the_mixed_table(tmp_path, capsys) -> None:
    out = tmp_path / "scale"
    argv = ["scale", "--scenario", "short", "--enforcers", "none,erg,erg_recover,qp:gi_numba",
            "--mpc-enforcers", "mpc:gi_numba", "--horizons", "5", "--observations", "60", "--repetitions", "1",
            "--no-figures", "--out", str(out)]
    assert cli.main(argv) == 0
    mixed = pd.read_csv(out / "mixed.csv")
    assert {"erg", "erg_recover", "qp:gi_numba", "none"} <= set(mixed["enforcer"])
    assert (mixed["ratio_36"] > 0).all()
    timing = pd.read_csv(out / "scaling.csv")
    assert set(timing.loc[timing["axis"] == "mixed", "rows"]) == {12, 20, 36}
    assert set(timing.loc[timing["axis"] == "pyramid", "rows"]) == {10, 18, 34}
    checks = pd.read_csv(out / "consistency.csv")
    bound = checks[checks["check"] == "max force-bound excess"]
    assert set(bound["enforcer"]) == {"erg_recover", "qp:gi_numba"} and bound["ok"].all()
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["timing_protocol"]["mixed_force_max_N"] > 0
    report = (out / "report.md").read_text()
    assert "Headline: the erg kernel step" in report
