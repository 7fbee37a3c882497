"""grfbench scale (bench/timing/scaling.py): the pyramids it replays, the nesting check, the ratio bounds, the fitted
exponents, and a small run of both axes end to end."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.cli import main as cli
from bench.timing import scaling
from bench.timing.replay import synthetic_observations
from governors import tip
from plant.exceptions import InputError
from tests.support.cli_fakes import one_error_line

MU_S = 0.05
OBS = synthetic_observations(160, mu_s=MU_S)


def test_with_pyramid_gives_the_normals_and_the_face_coefficient() -> None:
    inner = scaling.with_pyramid(OBS[:3], 8, "inner", MU_S)
    assert all(o.friction_faces.shape == (8, 2) for o in inner)
    assert inner[0].mu_s == pytest.approx(MU_S * math.cos(math.pi / 8), rel=1e-15)
    np.testing.assert_array_equal(inner[1].x_p, OBS[1].x_p)
    outer = scaling.with_pyramid(OBS[:1], 4, "outer", MU_S)[0]
    assert outer.mu_s == MU_S and np.array_equal(outer.friction_faces, tip.DEFAULT_FACES)


def test_ratio_bounds_are_the_corners_of_the_pyramids() -> None:
    assert scaling.ratio_bound(MU_S, 4, "outer") == pytest.approx(MU_S * math.sqrt(2.0))
    assert scaling.ratio_bound(MU_S, 4, "inner") == pytest.approx(MU_S)
    assert scaling.ratio_bound(MU_S, 16, "outer") == pytest.approx(MU_S / math.cos(math.pi / 16))
    assert scaling.ratio_bound(MU_S, 16, "inner") == pytest.approx(MU_S)


def test_the_target_violates_the_pyramids_in_their_nesting_order() -> None:
    target = scaling.target_forces(OBS)
    assert np.isfinite(target).all()
    order = ([(n, "outer") for n in tip.PYRAMID_FACE_COUNTS] + [(None, "cone")]
             + [(n, "inner") for n in reversed(tip.PYRAMID_FACE_COUNTS)])
    counts = [scaling.violated_steps(target, n, kind, MU_S) for n, kind in order]
    assert counts == sorted(counts) and counts[0] < counts[-1]  # the rows bind here, and differ between pyramids


def test_fitted_exponents_recover_a_power_law() -> None:
    rows = np.array([10, 18, 34, 10, 18, 34])
    timing = pd.DataFrame({"axis": "pyramid", "enforcer": "x", "layer": "kernel", "rows": rows,
                           "horizon": np.nan, "median_us": 0.2 * rows ** 1.5})
    horizon = pd.DataFrame({"axis": "horizon", "enforcer": "m", "layer": "kernel", "rows": [50, 100, 200],
                            "horizon": [5, 10, 20], "median_us": [1.0, 4.0, 16.0]})
    fits = scaling.fit_exponents(pd.concat([timing, horizon], ignore_index=True)).set_index("enforcer")
    assert fits.loc["x", "exponent"] == pytest.approx(1.5) and fits.loc["x", "against"] == "rows"
    assert fits.loc["m", "exponent"] == pytest.approx(2.0) and fits.loc["m", "points"] == 3


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_a_small_scaling_run_times_both_axes_and_passes_its_checks() -> None:
    result = scaling.scale(OBS, ["none", "erg", "erg_recover", "qp:gi_numba"], ["mpc:gi_numba"], MU_S,
                           max_observations=80, repetitions=1, horizons=(5, 10), pyramids=((4, "outer"), (16, "inner")))
    assert not result.errors
    t = result.timing
    kernel = t[(t["axis"] == "pyramid") & (t["layer"] == "kernel")]
    assert set(kernel["enforcer"]) == {"none", "erg", "erg_recover", "qp:gi_numba"}
    assert set(kernel["rows"]) == {10, 34}
    horizon = t[t["axis"] == "horizon"]
    assert set(horizon["horizon"]) == {5, 10} and set(horizon["rows"]) == {50, 100}
    assert set(horizon["layer"]) == {"kernel", "python call"}
    assert (t["median_us"] > 0).all()
    fits = result.fits
    assert len(fits[(fits["axis"] == "horizon") & (fits["enforcer"] == "mpc:gi_numba")]) == 2
    checks = result.consistency
    assert checks.loc[checks["check"] == "target violated steps", "ok"].all()
    strict = checks[(checks["check"] == "max friction ratio") & checks["ok"].notna()]
    assert set(strict["enforcer"]) == {"erg_recover", "qp:gi_numba"} and strict["ok"].astype(bool).all()


def test_scale_refuses_a_recorded_pyramid_it_would_replace(capsys) -> None:
    assert cli.main(["scale", "--scenario", "short", "--set", "model.pyramid_faces=8", "--out", "/tmp/never"]) == 2
    assert "four-face outer pyramid" in capsys.readouterr().err
    assert cli.main(["scale", "--scenario", "short", "--horizons", "5,x", "--out", "/tmp/never"]) == 2
    assert "--horizons" in capsys.readouterr().err


@pytest.mark.parametrize("horizons, pyramids, field", [
    ((5, 5), (), "horizons"), ((10, 5, 10), (), "horizons"),
    ((), ((4, "outer"), (8, "inner"), (4, "outer")), "pyramids")])
def test_scale_refuses_a_size_given_twice(horizons, pyramids, field) -> None:
    """A repeated horizon or pyramid would time the same configuration twice: duplicated rows, a fit over fewer
    distinct sizes than rows (an empty fit for ``5,5``)."""
    with pytest.raises(InputError, match=rf"^{field} = .*distinct values"):
        scaling.scale(OBS, ["none"], ["mpc:gi_numba"], MU_S, horizons=horizons, pyramids=pyramids)


@pytest.mark.parametrize("extra, needles", [
    (["--horizons", "5,5"], ["--horizons", "distinct", "5 repeats"]),
    (["--horizons", "10,5,10"], ["--horizons", "distinct", "10 repeats"]),
    (["--mpc-enforcers", "mpc:gi_numba,mpc:gi_numba"], ["--mpc-enforcers", "each enforcer once"]),
])
def test_the_scale_command_refuses_a_repeated_list_item_in_one_line(extra, needles, tmp_path, capsys) -> None:
    argv = ["scale", "--scenario", "short", "--enforcers", "none", *extra, "--out", str(tmp_path / "never")]
    assert cli.main(argv) == 2
    one_error_line(capsys, *needles)
    assert not (tmp_path / "never").exists()
