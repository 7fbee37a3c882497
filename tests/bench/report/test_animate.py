"""``grfbench animate`` (bench/report/animate.py), the foot columns of the log it draws, and the manifest's ``then``
commands that make a committed result's animation (bench/repro/reproduce.py). The drawing itself:
test_animation_view.py."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from PIL import Image

from bench import report
from bench.cli import main as cli
from bench.report import animate, animation_view
from bench.repro import reproduce
from bench.repro.manifest import ManifestError, load_manifest
from bench.store import metadata
from bench.store.summary import ResultsTable
from plant.state import LEG_NAMES
from tests.support.cli_fakes import one_error_line


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    """A comparison of none and erg on 2 steps of the short scenario, logs kept (no figures, no timing)."""
    out = tmp_path_factory.mktemp("animate") / "cmp"
    argv = ["-q", "compare", "--scenario", "short", "--enforcers", "none,erg", "--no-timing", "--no-figures",
            "--set", "run.n_steps=2", "--out", str(out)]
    assert cli.main(argv) == 0
    return out


@pytest.fixture(scope="module")
def erg_run():
    import bench

    return bench.run("short", "erg", record_observations=True, **{"run.n_steps": 2})


# --------------------------------------------------------- foot positions
def test_the_log_holds_every_foot_and_the_stance_feet_are_those_the_enforcer_saw(erg_run):
    log = erg_run.log
    dt = erg_run.scenario.control_dt_s
    pairs = {(0, 3): ("FR", "HL"), (1, 2): ("FL", "HR")}
    for obs in erg_run.observations[::97]:
        row = int(round(obs.time_s / dt))
        legs = pairs[tuple(obs.stance_pair)]
        logged = np.array([[log[f"foot_{leg}_{a}"].iat[row] for a in "xyz"] for leg in legs])
        assert np.array_equal(logged, obs.stance_feet)


def test_a_foot_carries_normal_force_only_at_or_below_the_ground(erg_run):
    """Paper eq. 7: u_z = max(0, -k z - d zdot) for z <= 0 and no force above the surface."""
    log = erg_run.log
    for leg in LEG_NAMES:
        z = log[f"foot_{leg}_z"].to_numpy()
        uz = log[f"grf_{leg}_z"].to_numpy()
        assert np.all(z[uz > 0] <= 0.0)
        assert np.all(uz[z > 0] == 0.0)
        assert (uz > 0).any() and (z > 0.05).any()  # it stands and it swings


def test_at_the_start_each_foot_stands_under_its_hip_pressed_in_by_a_quarter_of_the_weight(erg_run):
    """The preloaded standing state: feet under the hips, each at the static penetration m |g| / (4 k_gz)."""
    log, sc = erg_run.log, erg_run.scenario
    p = log[["p_x", "p_y", "p_z"]].to_numpy()[0]
    depth = sc.husky.mass * 9.81 / (4 * sc.ground.k_gz)
    for i, leg in enumerate(LEG_NAMES):
        foot = log[[f"foot_{leg}_{a}" for a in "xyz"]].to_numpy()[0]
        assert np.allclose(foot[:2], p[:2] + sc.husky.hip_offsets[i, :2], atol=1e-9)
        assert math.isclose(foot[2], -depth, rel_tol=1e-3)
        assert math.isclose(log[f"grf_{leg}_z"].iat[0], sc.husky.mass * 9.81 / 4, rel_tol=1e-3)


# ----------------------------------------------------------- the command
def test_animate_writes_a_gif_of_the_window_and_links_it_from_the_report(result_dir, capsys):
    start = time.perf_counter()
    argv = ["-q", "animate", str(result_dir), "--t0", "0.3", "--t1", "0.6", "--fps", "10"]
    assert cli.main(argv) == 0
    seconds = time.perf_counter() - start
    out = capsys.readouterr().out
    path = result_dir / "animation.gif"
    assert f"wrote {path} (4 frames" in out
    assert path.read_bytes()[:6] == b"GIF89a"
    with Image.open(path) as gif:
        assert gif.n_frames == 4  # 0.3, 0.4, 0.5, 0.6 s
        assert gif.info["duration"] == 100 and gif.info["loop"] == 0
        width = round(animate.DEFAULT_DPI * (2 * animation_view.CELL_WIDTH_IN + 0.3))  # two panels side by side
        assert gif.size[0] == width and 300 < gif.size[1] < 700
    assert 5_000 < path.stat().st_size < 2_000_000
    assert seconds < 60
    meta = metadata.read_metadata(result_dir)
    entry = meta[animate.ANIMATIONS_KEY]["animation.gif"]
    assert entry["command"] == "grfbench " + " ".join(argv) and entry["enforcers"] == ["none", "erg"]
    assert entry["frames"] == 4 and (entry["t0_s"], entry["t1_s"]) == (0.3, 0.6)
    text = (result_dir / "report.md").read_text()
    assert text.count("](animation.gif)") == 1 and text.index("### Animation") < text.index("## Known limitations")
    assert cli.main(argv[:-2] + ["--fps", "20"]) == 0  # again: the block is replaced, not repeated
    text = (result_dir / "report.md").read_text()
    assert text.count("](animation.gif)") == 1 and "--fps 20" in text
    with Image.open(path) as gif:
        assert gif.n_frames == 7
    # the report, when written again, keeps the link (it reads the animations from metadata.json)
    linked = (result_dir / "report.md").read_text()
    summary = ResultsTable.load(result_dir / "summary.csv").to_frame()
    report.write_report(result_dir, summary=summary, logs={}, metadata=metadata.read_metadata(result_dir),
                        figures=False)
    written = (result_dir / "report.md").read_text()

    def block(text):
        return text[text.index(animate.BLOCK_START):text.index("## Known limitations")]

    assert written.count("](animation.gif)") == 1 and block(written) == block(linked)


def test_one_enforcer_at_half_speed_to_another_file(result_dir, tmp_path, capsys):
    target = tmp_path / "erg.gif"
    assert cli.main(["-q", "animate", str(result_dir), "--enforcers", "erg", "--t0", "0.5", "--t1", "0.6",
                     "--speed", "0.5", "--out", str(target)]) == 0
    with Image.open(target) as gif:
        assert gif.n_frames == 5  # every 0.025 s of simulation time
        assert gif.size[0] == round(animate.DEFAULT_DPI * (animation_view.CELL_WIDTH_IN + 0.3))


def test_mp4_without_ffmpeg_falls_back_to_gif_with_a_one_line_note(result_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(animate, "ffmpeg_available", lambda: False)
    assert cli.main(["-q", "animate", str(result_dir), "--t0", "0.3", "--t1", "0.4",
                     "--out", str(tmp_path / "a.mp4")]) == 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("grfbench: note: ffmpeg not found")
    assert not (tmp_path / "a.mp4").exists()
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 3


@pytest.mark.parametrize("extra, needles", [
    (["--enforcers", "magic"], ["--enforcers", "magic", "none", "erg"]),
    (["--enforcers", "erg,erg"], ["--enforcers", "each enforcer once"]),
    (["--t0", "0.5", "--t1", "0.5"], ["--t0/--t1", "t0 < t1"]),
    (["--t0", "0.6", "--t1", "0.4"], ["--t0/--t1", "t0 < t1"]),
    (["--t0", "5", "--t1", "6"], ["--t0/--t1", "overlapping the logged time"]),
    (["--t0", "-1e300", "--t1", "-1e299"], ["--t0/--t1", "overlapping the logged time"]),  # parsed, then checked
    (["--speed", "0"], ["--speed", "> 0"]),
    (["--speed", "-1"], ["--speed"]),
    (["--speed", "nan"], ["--speed"]),
    (["--fps", "0"], ["--fps", "1 to 60"]),
    (["--speed", "0.001"], ["at most 3000 frames"]),
    (["--speed", "1e-10"], ["--t0/--t1", "at most 3000 frames"]),  # 1.8 TiB of frame times, never allocated
    (["--speed", "1e-300"], ["--t0/--t1", "at most 3000 frames"]),  # more frames than an array can index
    (["--speed", "1e-320"], ["--t0/--t1", "at most 3000 frames", "inf asked"]),  # window / step overflows
    (["--out", "movie.avi"], ["--out", ".gif or .mp4"]),
    (["--format", "mp4", "--out", "a.gif"], ["--out", "--format mp4"]),
    (["--out", "/nonexistent/dir/a.gif"], ["--out", "writable directory"]),
])
def test_bad_input_is_one_line_and_exit_2(result_dir, extra, needles, capsys):
    before = sorted(p.name for p in result_dir.iterdir())
    assert cli.main(["animate", str(result_dir), *extra]) == 2
    one_error_line(capsys, *needles)
    assert sorted(p.name for p in result_dir.iterdir()) == before  # nothing written, no leftovers


def test_too_many_frames_are_refused_before_any_frame_time_is_allocated(result_dir, capsys):
    """``--speed 1e-6`` asks for 4e6 frames: counted, not allocated (it peaked at 630 MB before the check)."""
    import tracemalloc

    tracemalloc.start()
    try:
        assert cli.main(["animate", str(result_dir), "--speed", "1e-6"]) == 2
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    one_error_line(capsys, "--t0/--t1", "at most 3000 frames")
    assert peak_bytes < 20e6, f"{peak_bytes / 1e6:.0f} MB allocated before the refusal"


def test_the_frame_count_is_arithmetic_and_matches_the_frame_times(result_dir):
    request, _, _ = animate.make_request(result_dir, speed=0.01, fps=20)
    assert request.frame_count == len(request.frame_times_s) > 1
    assert request.frame_times_s[-1] <= request.t1_s < request.frame_times_s[-1] + 0.01 / 20
    assert animate.frame_count(0.0, 1.0, 1.0, 20) == 21
    assert animate.frame_count(0.0, 1.0, 5e-324, 60) == math.inf


def test_a_directory_without_logs_is_refused(tmp_path, capsys):
    assert cli.main(["animate", str(tmp_path / "missing")]) == 2
    one_error_line(capsys, "DIR", "an existing result directory")
    assert cli.main(["animate", str(tmp_path)]) == 2
    one_error_line(capsys, "DIR", "metadata.json")
    (tmp_path / "metadata.json").write_text(json.dumps({"kind": "comparison", "enforcers": {"erg": {}}}))
    assert cli.main(["animate", str(tmp_path)]) == 2
    one_error_line(capsys, "DIR", "logs/*.parquet")


# -------------------------------------------------- manifest follow-ups
SMALL = ("grfbench compare --scenario short --enforcers none --no-timing --no-figures --set run.n_steps=1 "
         "--out reports/small")
THEN = "grfbench animate reports/small --t0 0.3 --t1 0.4 --fps 10"


def _manifest(root, then, command=SMALL):
    path = root / "reports" / "manifest.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    items = ", ".join(json.dumps(c) for c in then)
    path.write_text(f'[[result]]\nname = "small"\ncommand = "{command}"\nthen = [{items}]\n')
    return path


@pytest.mark.parametrize("then, needle", [
    ("grfbench animate reports/other", "DIR = reports/small"),
    ("grfbench report reports/small", "one of the verbs animate"),
    ("grfbench animate reports/small --out reports/small/a.mp4", "a GIF"),
    ("grfbench animate reports/small --out elsewhere.gif", "directly inside the result directory"),
    ("grfbench animate reports/small --speed", "expected one argument"),
    ("animate reports/small", "grfbench VERB"),
])
def test_a_bad_then_command_is_a_manifest_error(tmp_path, then, needle, capsys):
    path = _manifest(tmp_path, [then])
    with pytest.raises(ManifestError, match=needle):
        reproduce.resolve_all(load_manifest(path))
    assert cli.main(["reproduce", "--manifest", str(path), "--check"]) == 2
    one_error_line(capsys, "small.then[0]", needle)


def test_then_is_a_list_of_strings(tmp_path):
    path = tmp_path / "reports" / "manifest.toml"
    path.parent.mkdir(parents=True)
    path.write_text(f'[[result]]\nname = "small"\ncommand = "{SMALL}"\nthen = "{THEN}"\n')
    with pytest.raises(ManifestError, match="small.then"):
        load_manifest(path)


@pytest.mark.slow  # compiles another signature set / a whole reproduce: ~10-20 s cold
def test_reproduce_makes_the_animation_and_reruns_only_it_when_only_it_is_missing(tmp_path, capsys):
    path = _manifest(tmp_path, [THEN])
    out = tmp_path / "reports" / "small"
    assert cli.main(["reproduce", "--manifest", str(path)]) == 0
    assert f"{SMALL} && {THEN}" in capsys.readouterr().out
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 2
    meta = metadata.read_metadata(out)
    assert meta[animate.ANIMATIONS_KEY]["animation.gif"]["command"] == THEN
    assert "](animation.gif)" in (out / "report.md").read_text()
    assert cli.main(["reproduce", "--manifest", str(path), "--check"]) == 0
    capsys.readouterr()

    summary = (out / "summary.csv").stat().st_mtime_ns
    (out / "animation.gif").unlink()
    planned = reproduce.resolve_all(load_manifest(path))
    state = reproduce.check(planned)[0]
    assert state.reasons == ("missing animation.gif",) and state.follow_ups_only
    assert cli.main(["reproduce", "--manifest", str(path)]) == 0
    printed = capsys.readouterr().out
    assert f"to run: small (missing animation.gif): {THEN}" in printed
    # compare not rerun
    assert (out / "animation.gif").is_file() and (out / "summary.csv").stat().st_mtime_ns == summary

    changed = THEN.replace("--fps 10", "--fps 20")
    path = _manifest(tmp_path, [changed])
    assert (reproduce.check(reproduce.resolve_all(load_manifest(path)))[0].reasons
            == ("animation.gif made by another command",))
    capsys.readouterr()
