"""The two-plants page (studies/two_plants.py): tables from the result directories, rankings and their verdict."""

from __future__ import annotations

import json

import pytest

from bench.store import files
from bench.store.summary import ResultsTable
from studies import two_plants as tp
from tests.support.logs import synthetic_summary


def _result(directory, backend: str, values: dict[str, dict]) -> None:
    """A minimal compare result: summary.csv with the given metric values per enforcer, metadata.json."""
    table = ResultsTable()
    for i, (label, metrics) in enumerate(values.items()):
        row = synthetic_summary(i)
        row.update(metrics)
        table.update(label, row)
    directory.mkdir(parents=True)
    table.save(directory / "summary.csv")
    toml = '[scenario]\nname = "x"\n' + (f'[plant]\nbackend = "{backend}"\n' if backend != "hrom" else "")
    (directory / files.METADATA_FILE).write_text(json.dumps({"scenario_toml": toml, "git_revision": "abc"}))


HROM = {"none": {"sliding_distance_m": 0.0178, "friction_limit_steps": 3615, "model_violation_steps": 2413},
        "erg": {"sliding_distance_m": 0.0037, "friction_limit_steps": 2603, "model_violation_steps": 971},
        "qp": {"sliding_distance_m": 0.0033, "friction_limit_steps": 2504, "model_violation_steps": 0}}


def test_same_ranking_is_reported_as_same(tmp_path):
    _result(tmp_path / "h" / "s", "hrom", HROM)
    mujoco = {k: {**v, "sliding_distance_m": v["sliding_distance_m"] * 1.5} for k, v in HROM.items()}
    _result(tmp_path / "m" / "s", "mujoco", mujoco)
    page = tp.build_page(["s"], tmp_path / "h", tmp_path / "m")
    assert "The ranking of the enforcers is the same on both plants" in page
    assert "qp < erg < none" in page
    assert "| `erg` |" in page and "3.7 | 5.55 |" in page  # sliding [mm] side by side


def test_a_reversal_is_named(tmp_path):
    _result(tmp_path / "h" / "s", "hrom", HROM)
    mujoco = {k: dict(v) for k, v in HROM.items()}
    mujoco["erg"]["sliding_distance_m"] = 0.0020  # erg now slides less than qp
    _result(tmp_path / "m" / "s", "mujoco", mujoco)
    page = tp.build_page(["s"], tmp_path / "h", tmp_path / "m")
    assert "The ranking differs" in page
    assert "erg / qp" in page
    sliding = next(m for m in tp.METRICS if m.column == "sliding_distance_m")
    hrom = ResultsTable.load(tmp_path / "h" / "s" / "summary.csv").to_frame().set_index("enforcer")
    muj = ResultsTable.load(tmp_path / "m" / "s" / "summary.csv").to_frame().set_index("enforcer")
    r = tp.rank(sliding, hrom, muj, ["none", "erg", "qp"])
    assert r.reversals == (("erg", "qp"),) and not r.same
    assert r.tau == pytest.approx(1 / 3)


def test_near_equal_values_tie_and_a_tie_is_not_a_reversal(tmp_path):
    _result(tmp_path / "h" / "s", "hrom", HROM)
    mujoco = {k: dict(v) for k, v in HROM.items()}
    mujoco["erg"]["friction_limit_steps"] = 2510  # within 2 % of qp's 2504: a tie on MuJoCo
    _result(tmp_path / "m" / "s", "mujoco", mujoco)
    page = tp.build_page(["s"], tmp_path / "h", tmp_path / "m")
    assert "qp = erg < none" in page or "erg = qp < none" in page
    assert "tie on one plant only: erg / qp" in page
    assert "The ranking of the enforcers is the same" in page


def test_wrong_plant_or_missing_result_is_exit_2(tmp_path, capsys):
    _result(tmp_path / "h" / "s", "hrom", HROM)
    _result(tmp_path / "m" / "s", "hrom", HROM)  # made on the HROM, given as MuJoCo
    argv = ["--scenarios", "s", "--hrom-dir", str(tmp_path / "h"), "--mujoco-dir", str(tmp_path / "m"),
            "--out", str(tmp_path / "page.md")]
    assert tp.main(argv) == 2
    assert "mujoco plant" in capsys.readouterr().err
    assert tp.main(argv[:3] + [str(tmp_path / "nowhere")] + argv[4:]) == 2
    assert not (tmp_path / "page.md").exists()


def _sections_before_and_after(tmp_path, extra: dict, plant: str, toml: str) -> tuple[str, str]:
    """The page section of scenario ``s`` (both plants' results with ``extra`` summary values), first with no scenario
    text, then with ``plant``'s metadata holding the scenario text ``toml``."""
    for name in ("hrom", "mujoco"):
        _result(tmp_path / name / "s", name, {k: {**v, **extra} for k, v in HROM.items()})
    before, _ = tp.scenario_section("s", tmp_path / "hrom" / "s", tmp_path / "mujoco" / "s")
    meta = tmp_path / plant / "s" / files.METADATA_FILE
    meta.write_text(json.dumps({"scenario_toml": toml, "git_revision": "abc"}))
    after, _ = tp.scenario_section("s", tmp_path / "hrom" / "s", tmp_path / "mujoco" / "s")
    return "\n".join(before), "\n".join(after)


def test_a_scenario_with_actuators_gets_the_actuator_columns(tmp_path):
    toml = '[scenario]\nname = "x"\n[plant]\nbackend = "mujoco"\n[actuators]\nleg_force_max_N = 26.9\n'
    plain, text = _sections_before_and_after(tmp_path, {"actuator_saturated_fraction": 0.4}, "mujoco", toml)
    assert "saturated share" not in plain
    assert "saturated share (HROM) | saturated share (MuJoCo)" in text and "leg force peak [N] (MuJoCo)" in text


def test_a_steering_scenario_gets_the_path_columns_of_both_plants(tmp_path):
    """Issue 21: on a path that steers (here a circle) the page shows the path metrics of both plants side by side
    (cross-track RMS and max in cm, heading error, progress) and the speed along the path instead of along x; a
    straight scenario does not."""
    path = {"cross_track_rms_m": 0.0275, "cross_track_max_m": 0.061, "heading_error_rms_deg": 1.25,
            "path_progress_m": 3.08, "path_speed_mps": 0.29}
    toml = '[scenario]\nname = "x"\n[target]\nspeed_mps = 0.3\npath = "circle"\nradius_m = 1.0\n'
    straight, text = _sections_before_and_after(tmp_path, path, "hrom", toml)
    assert "cross-track" not in straight
    assert "cross-track RMS [cm] (HROM) | cross-track RMS [cm] (MuJoCo)" in text, text
    assert "heading error RMS [deg] (MuJoCo)" in text and "progress [m] (HROM)" in text
    assert "speed along the path [m/s] (HROM)" in text and "| speed [m/s] (HROM)" not in text
    assert "| 2.75 | 2.75 | 6.1 | 6.1 | 1.25 | 1.25 | 3.08 | 3.08 |" in text, text


@pytest.mark.parametrize("target, steers", [
    ({}, False), ({"path": "line"}, False), ({"path": "circle"}, True), ({"yaw_rate_dps": 30.0}, True),
    ({"lateral_speed_mps": 0.1}, True),
])
def test_the_path_columns_follow_whether_the_target_steers(target, steers):
    body = "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in target.items())
    assert tp._steers({"scenario_toml": f'[scenario]\nname = "x"\n[target]\n{body}'}) is steers
