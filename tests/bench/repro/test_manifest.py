"""The manifest of committed results (bench/repro/manifest.py): the committed one names every committed result
with the command that made it; a bad entry is one line and exit status 2."""

from __future__ import annotations

import json

import pytest

from bench.cli import main as cli
from bench.repro import reproduce
from bench.repro.manifest import ManifestError, load_manifest
from bench.store import files, fingerprint
from tests.support.cli_fakes import one_error_line


def test_the_committed_manifest_names_every_committed_result_with_its_recorded_command():
    manifest = load_manifest(reproduce.DEFAULT_MANIFEST)
    planned = {p.out_dir.resolve(): p for p in reproduce.resolve_all(manifest)}
    # every result directory at any depth (reports/mujoco/<scenario> too)
    committed = [p.parent for p in (fingerprint.SOURCE_ROOT / "reports").rglob(files.METADATA_FILE)]
    assert committed and set(d.resolve() for d in committed) <= set(planned)
    # an entry whose directory does not exist yet is a result still to generate (`grfbench reproduce` makes it,
    # `--check` reports it missing); it must not be a directory that holds something else
    for missing in set(planned) - set(d.resolve() for d in committed):
        assert not missing.exists(), missing
    for directory in committed:
        recorded = json.loads((directory / files.METADATA_FILE).read_text())["command"]
        assert planned[directory.resolve()].entry.command == recorded


BAD_MANIFESTS = {
    "unparseable": ("[[result]\nname = 1\n", "valid TOML"),
    "missing name": ('[[result]]\ncommand = "grfbench list"\n', "name"),
    "duplicate name": (
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o1"\n'
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o2"\n',
        "a name not used by another result",
    ),
    "unknown verb": ('[[result]]\nname = "a"\ncommand = "grfbench frobnicate --out o"\n', "invalid choice"),
    "verb without a result": ('[[result]]\nname = "a"\ncommand = "grfbench time --scenario short"\n',
                              "time only with --kernel and --out"),
    "a verb that writes nothing": ('[[result]]\nname = "a"\ncommand = "grfbench list"\n',
                                   "one of the verbs run, compare, sweep, time"),
    "refused command": ('[[result]]\nname = "a"\n'
                        'command = "grfbench compare --scenario short --enforcers magic --out o"\n', "magic"),
    "refused option": ('[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --jobs 2 --out o"\n',
                       "unrecognized arguments"),
    "not grfbench": ('[[result]]\nname = "a"\ncommand = "python -m bench compare"\n', "grfbench VERB"),
    "unknown key": ('[[result]]\nname = "a"\ncommand = "grfbench list"\nowner = "me"\n', "owner"),
    "same output twice": (
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o"\n'
        '[[result]]\nname = "b"\ncommand = "grfbench run --scenario short --enforcer erg --out o"\n',
        "an --out not already written by 'a'",
    ),
    "no results": ("# nothing\n", "at least one [[result]]"),
}


@pytest.mark.parametrize("case", sorted(BAD_MANIFESTS))
def test_a_bad_manifest_entry_is_one_line_and_exit_2(case, tmp_path, capsys):
    text, needle = BAD_MANIFESTS[case]
    path = tmp_path / "reports" / "manifest.toml"
    path.parent.mkdir()
    path.write_text(text)
    for extra in ([], ["--check"]):
        assert cli.main(["reproduce", "--manifest", str(path), *extra]) == 2
        one_error_line(capsys, str(path), needle)
    with pytest.raises(ManifestError):
        reproduce.resolve_all(load_manifest(path))
