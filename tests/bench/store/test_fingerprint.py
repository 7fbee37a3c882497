"""The fingerprint of a result (bench/store/fingerprint.py): which sources it covers, a new module without editing
a list, its JSON round trip and its parts, and every kind of metadata holding it."""

from __future__ import annotations

import json

from bench.store import fingerprint, metadata
from tests.support.sources import copy_sources


def test_fingerprint_covers_every_module_of_plant_and_governors_and_not_the_cli():
    files = fingerprint.source_files()
    for package in ("plant", "governors"):
        modules = (fingerprint.SOURCE_ROOT / package).glob("*.py")
        on_disk = sorted(p.relative_to(fingerprint.SOURCE_ROOT).as_posix() for p in modules)
        assert on_disk and set(on_disk) <= set(files)
    for name in ("bench/loop/run.py", "plant/layout.py", "bench/analysis/metrics.py", "bench/scenario/__init__.py",
                 "bench/analysis/schema.py"):
        assert name in files
    for name in ("bench/cli/main.py", "bench/runs/compare.py", "bench/report/writer.py", "bench/store/summary.py",
                 "bench/repro/reproduce.py", "bench/store/fingerprint.py"):
        assert name not in files


def test_a_new_module_is_fingerprinted_without_editing_the_list(tmp_path):
    code = copy_sources(tmp_path)
    before = fingerprint.file_hashes(code)
    (code / "governors" / "brand_new.py").write_text("X = 1\n")
    after = fingerprint.file_hashes(code)
    assert set(after) - set(before) == {"governors/brand_new.py"}
    stored = fingerprint.for_definition({}, files=before)
    added = fingerprint.differences(stored, fingerprint.for_definition({}, files=after))
    assert added == ["files added: governors/brand_new.py"]


def test_fingerprint_round_trips_through_json_and_separates_its_parts():
    base = {"scenario_toml": "[run]\nn_steps = 2\n", "enforcers": {"erg": {"name": "erg", "options": {}}}}
    fp = fingerprint.for_definition(base)
    again = fingerprint.Fingerprint.from_json(json.loads(json.dumps(fp.to_json())))
    assert again == fp and fingerprint.differences(again, fp) == []
    other_scenario = fingerprint.for_definition({**base, "scenario_toml": "[run]\nn_steps = 3\n"})
    assert fingerprint.differences(fp, other_scenario) == ["scenario changed"]
    other_options = fingerprint.for_definition({**base,
                                                "enforcers": {"erg": {"name": "erg", "options": {"alpha_r": 5}}}})
    assert fingerprint.differences(fp, other_options) == ["options changed"]
    swept = fingerprint.for_definition({**base, "sweep_key": "ground.mu_s", "sweep_values": [0.1, 0.2]})
    assert fingerprint.differences(fp, swept) == ["scenario changed"]


def test_every_kind_of_metadata_holds_the_fingerprint():
    meta = metadata.collect_metadata(scenario_name="x", scenario_text="[run]\n",
                                    extra={"enforcers": {"none": {"name": "none", "options": {}}}})
    stored = fingerprint.Fingerprint.from_json(meta["fingerprint"])
    assert stored == fingerprint.for_definition(meta)
    assert "plant/ground.py" in stored.files and "bench/cli/main.py" not in stored.files
