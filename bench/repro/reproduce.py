"""``grfbench reproduce``: rerun the manifest's commands, skipping current results; ``--check`` lists stale ones.

A result is **current** when its ``metadata.json`` holds a fingerprint (:mod:`bench.store.fingerprint`) equal
to the one its manifest command would produce now, it was made by that same command, and its result
table is there. Otherwise it is **stale**, for one or more of these reasons: ``missing directory``,
``missing metadata.json``, ``metadata.json unreadable``, ``no fingerprint``, ``files changed: ...``
(``added`` / ``removed``), ``scenario changed``, ``options changed: ...``, ``command changed``,
``incomplete``.

Checking runs nothing: every manifest command is parsed by the CLI's own parser and resolved as the
command would resolve it (scenario file + ``--set``, enforcer list + ``--option``, sweep grid), which
takes about a second. Running starts each command as ``python -m bench ARGS`` in the manifest's root,
with this source tree first on ``PYTHONPATH``, so the result is fingerprinted by the code that checks it,
and with a numba cache of its own source state (:func:`numba_cache_dir`); it dies with ``reproduce``, even on
``kill -9`` of it, and an interrupt of ``reproduce`` interrupts it (:class:`_Children`,
:mod:`bench.runs.lifeline`). Every ``--out`` must lie inside the manifest's root. A manifest entry's ``then``
commands (``grfbench animate`` of the result, :data:`FOLLOW_UP_VERBS`) run after its command; an
animation that is missing or was made by another command makes the result stale too, and when that is
all that is stale and the result's logs are there, only the ``then`` commands run.
A comparison replaces its directory atomically when complete; a sweep keeps its old ``sweep.csv`` until
every case is done and records its fingerprint last. Before a command runs its old result table is read,
and afterwards every difference beyond the timing columns is listed (:mod:`bench.repro.changes`).
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from bench.report import animate as _animate
from bench.repro import changes as _changes
from bench.repro.manifest import MANIFEST_RELATIVE, Manifest, ManifestEntry, ManifestError, load_manifest
from bench.runs import lifeline as _lifeline
from bench.runs import progress as _progress
from bench.store.files import METADATA_FILE
from bench.store.fingerprint import SOURCE_ROOT, Fingerprint, differences, file_hashes, for_definition, sources_digest
from plant.exceptions import GrfbenchError, InputError

#: The verbs a manifest command may use (those that write a result directory) -> the result table they write
#: (``time`` only with ``--kernel --out``: the embedded-cost tables; ``scale``: its pyramid checks, the table
#: that does not change with the machine's load; bench/runs/kernel.py).
RESULT_VERBS: dict[str, str] = {"run": "summary.csv", "compare": "summary.csv", "sweep": "sweep.csv",
                                "time": "kernel.csv", "scale": "consistency.csv", "robust": "cells.csv",
                                "qpbenchmark": "solvers.csv"}

#: The verbs a manifest entry's ``then`` commands may use: they write into the entry's result directory.
FOLLOW_UP_VERBS: tuple[str, ...] = ("animate",)

#: The manifest ``grfbench reproduce`` reads by default.
DEFAULT_MANIFEST = SOURCE_ROOT / MANIFEST_RELATIVE


@dataclass(frozen=True)
class Planned:
    """A manifest entry resolved as its command would resolve it, without running anything.

    Attributes
    ----------
    entry : ManifestEntry
    verb : str
        ``run``, ``compare``, ``sweep`` or ``robust``.
    out_dir : Path
        The result directory (``--out``, relative to the manifest's root).
    table_file : str
        Its result table (``summary.csv``, ``sweep.csv`` or ``cells.csv``).
    keys : tuple of str
        Columns that identify a row of that table.
    definition : dict
        What the fingerprint hashes (``scenario_toml``, ``enforcers``, and ``sweep_key`` / ``sweep_values``
        or ``robust``).
    follow_ups : tuple of FollowUp
        The entry's ``then`` commands, resolved.
    """

    entry: ManifestEntry
    verb: str
    out_dir: Path
    table_file: str
    keys: tuple[str, ...]
    definition: dict[str, Any] = field(repr=False)
    follow_ups: tuple["FollowUp", ...] = ()

    @property
    def name(self) -> str:
        """The manifest entry's name."""
        return self.entry.name


@dataclass(frozen=True)
class FollowUp:
    """A ``then`` command of a manifest entry: as written, split (without ``grfbench``), the file it writes."""

    command: str
    argv: tuple[str, ...]
    output: Path


@dataclass(frozen=True)
class Status:
    """Whether a result is current; ``reasons`` (empty when current) say why not.

    ``follow_ups_only``: every reason concerns a ``then`` command's output and the result's logs are there,
    so rerunning the ``then`` commands suffices.
    """

    name: str
    reasons: tuple[str, ...]
    follow_ups_only: bool = False

    @property
    def current(self) -> bool:
        """True when nothing makes the result stale."""
        return not self.reasons


@dataclass(frozen=True)
class Outcome:
    """One rerun: exit status of the command, wall time, its stderr, the changes and the status afterwards."""

    name: str
    returncode: int
    seconds: float
    stderr: str
    changes: tuple[_changes.Change, ...]
    after: Status


# ------------------------------------------------------------------ resolving
def resolve(entry: ManifestEntry, manifest: Manifest) -> Planned:
    """Parse ``entry``'s command with the CLI's parser and resolve its scenario, enforcers and grid.

    Raises
    ------
    ManifestError
        If the CLI would refuse the command (exit 2), or its verb does not write a result directory.
    """
    from bench.cli.arguments import check_counts
    from bench.loop.enforcers import parse_enforcers
    from bench.runs import sweep
    from bench.runs.compare import enforcers_metadata, load_scenario_with_sets, scenario_text

    where, key = str(manifest.path), f"{entry.name}.command"
    args = _parsed(where, key, entry.command, entry.argv, tuple(RESULT_VERBS), "writes a result")
    if args.command == "time" and not (args.kernel and args.out):
        raise ManifestError(where, key, entry.command,
                            "a command that writes a result directory (time only with --kernel and --out)")
    try:
        check_counts(args)
        with contextlib.chdir(manifest.root):  # relative scenario paths are relative to the root
            scenario, set_overrides = load_scenario_with_sets(args.scenario, args.set)
            one = args.command in ("run", "qpbenchmark")
            specs = parse_enforcers(args.enforcer if one else args.enforcers, args.option)
            definition: dict[str, Any] = {
                "scenario_toml": scenario_text(scenario),
                "enforcers": enforcers_metadata(specs),
            }
            keys: tuple[str, ...] = ("enforcer",)
            if args.command == "sweep":
                grid = [sweep.parse_grid(g) for g in args.grid]
                if len(grid) != 1:
                    raise InputError("--grid", " ".join(args.grid), "exactly one --grid")
                sweep_key, values = sweep.resolve_grid(scenario, grid[0])
                definition.update(sweep_key=sweep_key, sweep_values=list(values))
                keys = ("enforcer", sweep_key.rsplit(".", 1)[-1])
            if args.command == "scale":  # its deterministic table: the pyramid checks, one row per check
                keys = ("enforcer", "check", "pyramid", "faces")
                # the MPC backends of the horizon axis, named as the scale command's metadata names them
                mpc_specs = parse_enforcers(args.mpc_enforcers,
                                            [o for o in (args.option or []) if o.startswith("mpc.")])
                definition["enforcers"] = {**definition["enforcers"], **{
                    f"{k} (horizon axis)": v for k, v in enforcers_metadata(mpc_specs).items()}}
            if args.command == "qpbenchmark":  # the exported steps are part of what the result is
                from bench.runs.qpbench import DEFAULT_EVERY, definition_enforcers

                every = DEFAULT_EVERY if args.every is None else args.every
                definition["enforcers"] = definition_enforcers(specs[0], every, args.max_problems)
                keys = ("solver", "settings")
            if args.command == "robust":
                from bench.runs import robust

                plan = robust.make_plan(scenario=scenario, scenario_arg=args.scenario, overrides=set_overrides,
                                        vary=args.vary, enforcers=specs, trials=args.trials,
                                        seed=0 if args.seed is None else args.seed, success=args.success)
                definition["robust"] = plan.definition()
                keys = ("enforcer", *plan.keys)
    except GrfbenchError as exc:
        raise ManifestError(where, key, entry.command, f"a command the CLI accepts ({_one_line(exc)})") from None
    out_dir = _result_directory(where, entry, args.out, manifest)
    follow_ups = tuple(_follow_up(entry, manifest, i, out_dir) for i in range(len(entry.then_argv)))
    return Planned(entry, args.command, out_dir, RESULT_VERBS[args.command], keys, definition, follow_ups)


def _result_directory(where: str, entry: ManifestEntry, out: str, manifest: Manifest) -> Path:
    """The result directory ``--out`` of ``entry`` (relative to the manifest's root), which ``reproduce`` replaces.

    Raises
    ------
    ManifestError
        Naming the entry and ``--out`` if ``out`` is absolute, or if, with ``..`` and symlinks followed, it is
        not strictly inside the manifest's root or it holds the manifest itself (the root, ``reports/``): a
        rerun would replace a directory that is not this manifest's result.
    """
    key = f"{entry.name}.command: --out"
    root = manifest.root.resolve()
    if Path(out).is_absolute():
        raise ManifestError(where, key, out, f"a directory inside the manifest's root {root}, as a relative path")
    target = (root / out).resolve()
    if not target.is_relative_to(root) or manifest.path.resolve().is_relative_to(target):
        raise ManifestError(where, key, out, f"a directory inside the manifest's root {root}, not holding the "
                            f"manifest (with '..' and symlinks followed it is {target})")
    return manifest.root / out


def _parsed(where: str, key: str, command: str, argv: Sequence[str], verbs: Sequence[str], writes: str):
    """``argv`` parsed by the CLI's parser (:mod:`bench.cli.arguments`); a :class:`ManifestError` naming ``key``
    when the CLI would refuse it, for ``--help``, or when its verb is not one of ``verbs``."""
    from bench.cli.arguments import build_parser

    try:
        args = build_parser().parse_args(list(argv))
    except GrfbenchError as exc:
        raise ManifestError(where, key, command, f"a command the CLI accepts ({_one_line(exc)})") from None
    except SystemExit:  # --help
        raise ManifestError(where, key, command, f"a command that {writes} (not --help)") from None
    if args.command not in verbs:
        raise ManifestError(where, key, command, f"a command with one of the verbs {', '.join(verbs)}")
    return args


def _follow_up(entry: ManifestEntry, manifest: Manifest, index: int, out_dir: Path) -> FollowUp:
    """Resolve ``entry.then[index]``: a ``grfbench animate`` of ``out_dir`` writing a GIF into it."""
    command, argv = entry.then[index], entry.then_argv[index]
    where, key = str(manifest.path), f"{entry.name}.then[{index}]"
    args = _parsed(where, key, command, argv, FOLLOW_UP_VERBS, "writes into the result")
    if (manifest.root / args.dir).resolve() != out_dir.resolve():
        raise ManifestError(where, key, command, f"an animation of this result's directory (DIR = "
                            f"{os.path.relpath(out_dir, manifest.root)}, the command's --out)")
    fmt = args.format or (Path(args.out).suffix.lstrip(".").lower() if args.out else _animate.FORMATS[0])
    output = manifest.root / (args.out if args.out else Path(args.dir) / f"{_animate.DEFAULT_NAME}.{fmt}")
    if fmt != "gif":
        raise ManifestError(where, key, command, "a GIF (an MP4 depends on ffmpeg being installed where it runs)")
    if output.resolve().parent != out_dir.resolve():
        raise ManifestError(where, key, command,
                            "an --out directly inside the result directory (it is recorded and linked there)")
    return FollowUp(command, tuple(argv), output)


def resolve_all(manifest: Manifest) -> list[Planned]:
    """:func:`resolve` every entry (so one bad entry stops everything) and check no two write the same directory."""
    planned = [resolve(entry, manifest) for entry in manifest.entries]
    owners: dict[Path, str] = {}
    for item in planned:
        target = item.out_dir.resolve()
        if target in owners:
            raise ManifestError(str(manifest.path), f"{item.name}.command", item.entry.command,
                                f"an --out not already written by {owners[target]!r}")
        owners[target] = item.name
    return planned


# ------------------------------------------------------------------- checking
def status(planned: Planned, files: Mapping[str, str]) -> Status:
    """Compare the stored result of ``planned`` with what its command would produce from the sources hashed in
    ``files``."""
    out = planned.out_dir
    if not out.is_dir():
        return Status(planned.name, ("missing directory",))
    if not (out / METADATA_FILE).is_file():
        return Status(planned.name, ("missing metadata.json",))
    try:
        meta = json.loads((out / METADATA_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return Status(planned.name, ("metadata.json unreadable",))
    if not isinstance(meta, dict):
        return Status(planned.name, ("metadata.json unreadable",))
    reasons: list[str] = []
    if "fingerprint" not in meta:
        reasons.append("no fingerprint")
    else:
        try:
            stored = Fingerprint.from_json(meta["fingerprint"])
        except InputError:
            reasons.append("fingerprint unreadable")
        else:
            for reason in differences(stored, for_definition(planned.definition, files=files)):
                if reason == "options changed":
                    reason = ("options changed: "
                              f"{_options_detail(meta.get('enforcers'), planned.definition['enforcers'])}")
                reasons.append(reason)
    recorded = _split(str(meta.get("command", "")))
    if recorded != ["grfbench", *planned.entry.argv]:
        reasons.append(f"command changed (made by: {meta.get('command') or '(none recorded)'})")
    if not (out / planned.table_file).is_file():
        reasons.append(f"incomplete (no {planned.table_file})")
    follow = _follow_up_reasons(planned, meta)
    logs = out / "logs"
    have_logs = all((logs / f"{label}.parquet").is_file() for label in planned.definition.get("enforcers", {}))
    return Status(planned.name, tuple(reasons + follow), follow_ups_only=bool(follow) and not reasons and have_logs)


def _follow_up_reasons(planned: Planned, meta: Mapping[str, Any]) -> list[str]:
    """Why the ``then`` outputs of ``planned`` are stale: missing, or recorded with another command."""
    recorded = meta.get(_animate.ANIMATIONS_KEY)
    recorded = recorded if isinstance(recorded, Mapping) else {}
    reasons = []
    for item in planned.follow_ups:
        name = item.output.name
        entry = recorded.get(name)
        if not item.output.is_file():
            reasons.append(f"missing {name}")
        elif not isinstance(entry, Mapping) or _split(str(entry.get("command", ""))) != ["grfbench", *item.argv]:
            reasons.append(f"{name} made by another command")
    return reasons


def check(planned: Sequence[Planned], root: str | Path = SOURCE_ROOT) -> list[Status]:
    """The status of every planned result, hashing the sources under ``root`` once."""
    files = file_hashes(root)
    return [status(item, files) for item in planned]


def _options_detail(stored: Any, current: Mapping[str, Any]) -> str:
    old = dict(stored) if isinstance(stored, Mapping) else {}
    parts = []
    added = [k for k in current if k not in old]
    removed = [k for k in old if k not in current]
    differ = [k for k in current if k in old and json.dumps(old[k], sort_keys=True, default=str)
              != json.dumps(current[k], sort_keys=True, default=str)]
    if added:
        parts.append(f"enforcers added {', '.join(added)}")
    if removed:
        parts.append(f"enforcers removed {', '.join(removed)}")
    if differ:
        parts.append(f"options of {', '.join(differ)} differ")
    if not parts:
        parts.append("enforcer order differs")
    return "; ".join(parts)


def _split(command: str) -> list[str]:
    try:
        return shlex.split(command)
    except ValueError:
        return [command]


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


# -------------------------------------------------------------------- running
class _Children:
    """The command processes running now, so that an interrupt can stop every one of them, and none starts after.

    Each command is started by :func:`bench.runs.lifeline.start_tied`: it dies with this process even on
    ``kill -9`` of it (it gets SIGTERM, unwinds and keeps its previous result), and it has a session of its own,
    so a terminal's Ctrl-C reaches only ``reproduce``, which interrupts each command once (:meth:`interrupt_all`).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._procs: set[subprocess.Popen] = set()
        self._stopping = False

    def start(self, args: Sequence[str], **popen: Any) -> subprocess.Popen | None:
        """Start ``args`` tied to this process (keywords to :class:`subprocess.Popen`); None once stopping."""
        with self._lock:
            if self._stopping:
                return None
            proc = _lifeline.start_tied(args, **popen)
            self._procs.add(proc)
            return proc

    def discard(self, proc: subprocess.Popen) -> None:
        with self._lock:
            self._procs.discard(proc)

    def interrupt_all(self, grace_s: float = _lifeline.STOP_GRACE_S) -> None:
        """Start no more commands; SIGINT every running one (each then discards its staging directory and exits),
        kill its process group after ``grace_s`` [s]."""
        with self._lock:
            self._stopping = True
            procs = list(self._procs)
        _lifeline.stop_tied(procs, grace_s)


def numba_cache_dir(code_root: Path = SOURCE_ROOT) -> Path:
    """The numba cache directory of the commands ``reproduce`` runs: one per state of the fingerprinted sources.

    numba invalidates a cached function when its own file changes, not when a function it calls from
    another module does, so a cache kept across a code change can run stale machine code (seen here: after
    the plant state grew, a closed-loop test aborted until the old cache was deleted). A cache keyed by
    :func:`bench.store.fingerprint.sources_digest` is reused only by the exact sources it was compiled from.
    """
    return Path(tempfile.gettempdir()) / f"grfbench-numba-{sources_digest(root=code_root)[:16]}"


def command_env(code_root: Path = SOURCE_ROOT) -> dict[str, str]:
    """Environment of a command: ``code_root`` first on ``PYTHONPATH``, ``NUMBA_CACHE_DIR`` (unless set) from
    :func:`numba_cache_dir`."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(code_root)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.setdefault("NUMBA_CACHE_DIR", str(numba_cache_dir(code_root)))
    return env


def run_planned(planned: Planned, root: Path, *, code_root: Path = SOURCE_ROOT, children: _Children | None = None,
                follow_ups_only: bool = False) -> Outcome:
    """Run one manifest command (``python -m bench ARGS`` in ``root``) and then its ``then`` commands (only
    those with ``follow_ups_only``), then diff its table and check it again."""
    old = _changes.read_table(planned.out_dir / planned.table_file)
    env = command_env(code_root)
    start = time.perf_counter()
    returncode, stderr = 0, ""
    if not follow_ups_only:
        returncode, stderr = _run_command(planned.entry.argv, root, env, children)
    for item in planned.follow_ups:
        if returncode != 0:
            break
        returncode, more = _run_command(item.argv, root, env, children)
        stderr += more
    seconds = time.perf_counter() - start
    found: list[_changes.Change] = []
    if returncode == 0 and not follow_ups_only:
        found = _changes.table_changes(planned.name, old, _changes.read_table(planned.out_dir / planned.table_file),
                                       planned.keys)
    after = status(planned, file_hashes(code_root))
    return Outcome(planned.name, returncode, seconds, stderr, tuple(found), after)


def _run_command(argv: Sequence[str], root: Path, env: Mapping[str, str],
                 children: _Children | None) -> tuple[int, str]:
    """``python -m bench ARGV`` in ``root``, tied to this process: (exit status, stderr); (130, why) without
    starting it once ``children`` is stopping."""
    children = _Children() if children is None else children
    proc = children.start([sys.executable, "-m", "bench", *argv], cwd=root, env=dict(env), stdin=subprocess.DEVNULL,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if proc is None:
        return 130, f"not started: reproduce is stopping (grfbench {shlex.join(argv)})\n"
    try:
        _, stderr = proc.communicate()
    finally:
        children.discard(proc)
    return proc.returncode, stderr


def run_all(
    todo: Sequence[Planned],
    root: Path,
    *,
    jobs: int = 1,
    progress: bool = False,
    say: Callable[[str], None] = print,
    code_root: Path = SOURCE_ROOT,
    follow_ups_only: Sequence[str] = (),
) -> list[Outcome]:
    """Run ``todo`` with up to ``jobs`` commands at once; returns the outcomes in ``todo``'s order.

    The results named in ``follow_ups_only`` run only their ``then`` commands.

    An interrupt (Ctrl-C) cancels the commands not yet started, interrupts the running ones (each keeps
    its previous result) and is raised again.
    """
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="reproduce", unit="result")
        say = bar.write
    outcomes: dict[str, Outcome] = {}
    children = _Children()
    pool = ThreadPoolExecutor(max_workers=max(1, int(jobs)))
    try:
        futures = [pool.submit(run_planned, item, root, code_root=code_root, children=children,
                               follow_ups_only=item.name in follow_ups_only) for item in todo]
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[outcome.name] = outcome
            state = "done" if outcome.returncode == 0 else f"FAILED (exit {outcome.returncode})"
            _progress.phase(f"{outcome.name}: {state} in {outcome.seconds:.0f} s ({len(outcomes)} of {len(todo)})")
            say(_outcome_line(outcome))
            if bar is not None:
                bar.update(1)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        children.interrupt_all()
        raise
    finally:
        pool.shutdown(wait=True)
        if bar is not None:
            bar.close()
    return [outcomes[item.name] for item in todo]


def _outcome_line(outcome: Outcome) -> str:
    lines = []
    if outcome.returncode != 0:
        lines.append(f"{outcome.name}: FAILED (exit {outcome.returncode}) after {outcome.seconds:.0f} s")
    elif not outcome.after.current:
        lines.append(f"{outcome.name}: ran in {outcome.seconds:.0f} s but is still stale: "
                     f"{'; '.join(outcome.after.reasons)}")
    else:
        lines.append(f"{outcome.name}: done in {outcome.seconds:.0f} s, {len(outcome.changes)} change(s) beyond timing")
    tail = [line for line in outcome.stderr.splitlines() if line.strip()]
    if outcome.returncode != 0:
        tail = tail[-10:]
    else:
        tail = [line for line in tail if "warning" in line or "error" in line]
    lines += [f"  {outcome.name}| {line}" for line in tail]
    return "\n".join(lines)


# ---------------------------------------------------------------- the command
def format_statuses(statuses: Sequence[Status]) -> str:
    """One line per result: its name and ``current`` or ``stale: reasons``."""
    width = max((len(s.name) for s in statuses), default=0)
    return "\n".join(f"{s.name.ljust(width)}  {'current' if s.current else 'stale: ' + '; '.join(s.reasons)}"
                     for s in statuses)


def reproduce(
    *,
    manifest_path: str | Path | None = None,
    only: Sequence[str] | None = None,
    jobs: int = 1,
    force: bool = False,
    check_only: bool = False,
    progress: bool = False,
    code_root: Path = SOURCE_ROOT,
) -> int:
    """``grfbench reproduce``; returns the exit status.

    Returns
    -------
    int
        ``--check``: 0 when every selected result is current, 1 when any is stale. Otherwise: 0 when every
        command that ran succeeded and left a current result, 1 when any failed. Bad manifest: raises
        :class:`~bench.repro.manifest.ManifestError` (the CLI turns it into one line and status 2).
    """
    manifest = load_manifest(manifest_path if manifest_path is not None else DEFAULT_MANIFEST)
    planned = resolve_all(manifest)
    selected = {e.name for e in manifest.select(list(only or []))}
    planned = [p for p in planned if p.name in selected]
    statuses = check(planned, code_root)
    if check_only:
        print(format_statuses(statuses))
        stale = [s for s in statuses if not s.current]
        if stale:
            print(f"{len(stale)} of {len(statuses)} results stale: regenerate them with `grfbench reproduce`")
            return 1
        print(f"all {len(statuses)} results current")
        return 0
    todo = [p for p, s in zip(planned, statuses) if force or not s.current]
    skipped = [p.name for p, s in zip(planned, statuses) if s.current and not force]
    if skipped:
        print(f"current, skipped (--force reruns them): {', '.join(skipped)}")
    if not todo:
        print("nothing to run")
        return 0
    only_then = [p.name for p, s in zip(planned, statuses) if s.follow_ups_only and not force]
    _progress.phase(f"reproduce: {len(todo)} result{'s' if len(todo) != 1 else ''} to run, {int(jobs)} at once: "
                    f"{', '.join(p.name for p in todo)}")
    _progress.say_compiling("reproduce", "reproduce", root=code_root,
                            cache_dir=command_env(code_root)["NUMBA_CACHE_DIR"])
    for item, state in zip(planned, statuses):
        if item in todo:
            commands = ([f.command for f in item.follow_ups] if item.name in only_then
                        else [item.entry.command, *item.entry.then])
            print(f"to run: {item.name} ({'forced' if state.current else '; '.join(state.reasons)}): "
                  f"{' && '.join(commands)}")
    outcomes = run_all(todo, manifest.root, jobs=jobs, progress=progress, code_root=code_root,
                       follow_ups_only=only_then)
    ran = [o for o in outcomes if o.returncode == 0]
    print()
    print("What changed beyond the timing columns:")
    print(_changes.format_changes([c for o in ran for c in o.changes], [o.name for o in ran])
          or "(nothing ran successfully)")
    bad = [o.name for o in outcomes if o.returncode != 0 or not o.after.current]
    if bad:
        print(f"{len(bad)} of {len(outcomes)} results failed or are still stale: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0
