"""The workloads whose first-run compiles :mod:`bench.timing.compile` measures, and how one is run.

A workload is a Python command line (``python3 -m bench compare --scenario paper ...``, an import of every
project module, the test collection). :func:`run_workload` runs it in a fresh subprocess with its own empty
numba cache (``NUMBA_CACHE_DIR`` in a scratch directory: the checkout's ``__pycache__`` is neither read nor
written, nor is its bytecode, which goes to ``PYTHONPYCACHEPREFIX``) and the recorder of
:mod:`bench.timing.compile_events` in every process it starts (a ``sitecustomize`` hook first on
``PYTHONPATH``: pool and Dask workers record too); run again on the same cache, it is the second run.

:func:`default_workloads` discovers what it measures: the project's modules (every ``*.py`` of the packages
``pyproject.toml`` installs) and the default enforcers (:data:`bench.loop.enforcers.DEFAULT_COMPARISON`).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

from bench.loop.enforcers import DEFAULT_COMPARISON
from bench.timing import compile_events

ROOT = Path(__file__).resolve().parents[2]
"""The checkout whose code is measured (the directory holding ``pyproject.toml``)."""

SCENARIO = "paper"
"""The scenario of the closed-loop workloads: the README's first command's."""

IMPORT_SCRIPT = """import importlib, sys, traceback
for name in sys.argv[1:]:
    try:
        importlib.import_module(name)
    except Exception:
        print(f"import {name} failed:", traceback.format_exc().splitlines()[-1], file=sys.stderr)
"""
"""``python3 -c`` body of the import workload: each module named on the command line, in turn."""


@dataclass(frozen=True)
class Workload:
    """One measured command.

    Attributes
    ----------
    name : str
        Short name (``--commands``), e.g. ``compare``, ``run:erg``.
    argv : tuple of str
        Arguments of ``python3``; ``{out}`` stands for a fresh output directory of each run.
    description : str
        What it runs, for the report (the command as a user would type it).
    in_root : bool
        Run in the checkout's root (the test session); otherwise in a scratch directory.
    default : bool
        Measured without ``--commands``; the others only when named (the whole test session: minutes).
    """

    name: str
    argv: tuple[str, ...]
    description: str
    in_root: bool = False
    default: bool = True


@dataclass
class WorkloadRun:
    """One run of a workload: ``phase`` ``"first"`` (empty cache) or ``"again"`` (the cache the first left).

    ``wall_s`` is the subprocess's elapsed time and ``cpu_s`` the user + system CPU time of it and of the
    processes it waited for [s]; ``records`` every record of :mod:`bench.timing.compile_events`, each with
    ``workload`` and ``phase`` added.
    """

    workload: Workload
    phase: str
    returncode: int
    wall_s: float
    cpu_s: float
    root_pid: int
    records: list[dict[str, Any]] = field(default_factory=list)
    stderr_tail: str = ""
    load_average: tuple[float, float] = (float("nan"), float("nan"))
    """The machine's 1-minute load average at the run's start and end."""

    @property
    def ok(self) -> bool:
        return self.returncode == 0


# ------------------------------------------------------------------ what is measured
def project_packages(root: Path = ROOT) -> tuple[str, ...]:
    """The top-level packages ``pyproject.toml`` installs (``[tool.setuptools.packages.find] include``)."""
    config = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    include = config.get("tool", {}).get("setuptools", {}).get("packages", {}).get("find", {}).get("include", [])
    names = sorted({str(p).split(".")[0].rstrip("*") for p in include})
    return tuple(n for n in names if (root / n / "__init__.py").is_file())


def project_modules(root: Path = ROOT, packages: Sequence[str] | None = None) -> list[str]:
    """Every importable module of the project's packages, dotted, sorted (``__main__`` modules left out: their
    import runs a program)."""
    out = []
    for package in packages or project_packages(root):
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" in path.parts or path.name == "__main__.py":
                continue
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out.append(".".join(parts))
    return sorted(out)


def _bench(*args: str) -> tuple[str, ...]:
    return ("-m", "bench", *args)


def default_workloads(root: Path = ROOT) -> list[Workload]:
    """The workloads of issue 29: the imports, ``compare`` on the paper scenario, ``run`` with each default
    enforcer alone, the MuJoCo plant, ``time --kernel``, ``robust`` on a local pool and on Dask, the default
    test session's collection, and the whole default test session (``default=False``: measured when named)."""
    paper = ("--scenario", SCENARIO)
    out = [Workload("import", ("-c", IMPORT_SCRIPT, *project_modules(root)),
                    "import every project module (plant, governors, bench, studies) in one process"),
           Workload("compare", _bench("compare", *paper, "--out", "{out}"), f"grfbench compare --scenario {SCENARIO}")]
    for label in DEFAULT_COMPARISON:
        out.append(Workload(f"run:{label}", _bench("run", *paper, "--enforcer", label, "--out", "{out}"),
                            f"grfbench run --scenario {SCENARIO} --enforcer {label}"))
    out.append(Workload("mujoco", _bench("run", *paper, "--set", "plant.backend=mujoco", "--enforcer", "none",
                                         "--out", "{out}"),
                        f"grfbench run --scenario {SCENARIO} --set plant.backend=mujoco --enforcer none"))
    kernel = ("time", "--kernel", *paper, "--repetitions", "1", "--observations", "500", "--run-observations", "2000")
    out.append(Workload("time-kernel", _bench(*kernel, "--out", "{out}"),
                        "grfbench " + " ".join(kernel) + " (every default enforcer; fewer samples than the default: "
                        "the same kernels)"))
    robust = ("robust", "--scenario", "short", "--vary", "ground.mu_s=0.5,0.6", "--trials", "1",
              "--enforcers", "none,erg,qp:gi_numba,mpc:gi_numba", "--batch", "1")
    out.append(Workload("robust-pool", _bench(*robust, "--jobs", "2", "--out", "{out}"),
                        "grfbench " + " ".join(robust) + " --jobs 2 (a local pool of 2 workers)"))
    out.append(Workload("robust-dask", _bench(*robust, "--dask", "local", "--jobs", "2", "--out", "{out}"),
                        "grfbench " + " ".join(robust) + " --dask local --jobs 2 (a Dask LocalCluster of 2 workers)"))
    out.append(Workload("tests-collect", ("-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"),
                        "python3 -m pytest --collect-only -q (the default test session's imports)", in_root=True))
    out.append(Workload("tests", ("-m", "pytest", "-q", "-p", "no:cacheprovider"),
                        "python3 -m pytest -q (the default test session; only when named)", in_root=True,
                        default=False))
    return out


def select(workloads: Sequence[Workload], names: Sequence[str]) -> list[Workload]:
    """The workloads named (a name ending in ``*`` takes every one it starts: ``run:*``), in the given order.

    Raises
    ------
    KeyError
        For a name that matches no workload (its message lists the names).
    """
    chosen: list[Workload] = []
    for name in names:
        matches = [w for w in workloads if (w.name.startswith(name[:-1]) if name.endswith("*") else w.name == name)]
        if not matches:
            raise KeyError(f"no workload {name!r}; known: {', '.join(w.name for w in workloads)}")
        chosen += [w for w in matches if w not in chosen]
    return chosen


# ------------------------------------------------------------------ running one
def write_hook(directory: Path) -> Path:
    """Write the recorder's ``sitecustomize.py`` into ``directory`` (created); returns ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "sitecustomize.py").write_text(compile_events.hook_source(), encoding="utf-8")
    return directory


def workload_environment(hook_dir: Path, cache_dir: Path, bytecode_dir: Path, events_dir: Path,
                         root: Path = ROOT) -> dict[str, str]:
    """The environment of a measured subprocess: this one's, with the numba cache, the bytecode cache and the
    records in the scratch directories, and the hook then ``root`` first on ``PYTHONPATH``."""
    env = dict(os.environ)
    path = [str(hook_dir), str(root)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env.update({"NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPYCACHEPREFIX": str(bytecode_dir),
                compile_events.EVENTS_ENV: str(events_dir), "PYTHONPATH": os.pathsep.join(path)})
    for name in ("NUMBA_DISABLE_JIT", "NUMBA_CACHE_LOCATOR_CLASSES"):  # they would change what is measured
        env.pop(name, None)
    return env


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_workload(workload: Workload, scratch: Path, hook_dir: Path, phase: str, *, root: Path = ROOT,
                 timeout_s: float | None = None) -> WorkloadRun:
    """Run ``workload`` once in a subprocess; its cache lives in ``scratch/cache`` (empty before the first run
    of a fresh ``scratch``), its records in ``scratch/events-PHASE``, its output in ``scratch/out-PHASE``.

    A command that fails, or runs past ``timeout_s``, is a run with a non-zero ``returncode`` (-9 for the
    timeout) and the end of its stderr: the records written until then are kept.
    """
    events_dir, out_dir = scratch / f"events-{phase}", scratch / f"out-{phase}"
    events_dir.mkdir(parents=True, exist_ok=True)
    env = workload_environment(hook_dir, scratch / "cache", scratch / "bytecode", events_dir, root)
    argv = [sys.executable] + [a.replace("{out}", str(out_dir)) for a in workload.argv]
    stdout_path, stderr_path = scratch / f"stdout-{phase}.txt", scratch / f"stderr-{phase}.txt"
    cwd = root if workload.in_root else scratch
    cpu0, start, load0 = _children_cpu_s(), time.perf_counter(), os.getloadavg()[0]
    with open(stdout_path, "wb") as stdout, open(stderr_path, "wb") as stderr:
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL)
        try:
            returncode = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            returncode = -9
    wall, cpu = time.perf_counter() - start, _children_cpu_s() - cpu0
    records = [dict(r, workload=workload.name, phase=phase) for r in compile_events.read_records(events_dir)]
    tail = "" if returncode == 0 else "\n".join(stderr_path.read_text(errors="replace").splitlines()[-5:])
    run = WorkloadRun(workload, phase, returncode, wall, cpu, proc.pid, records, tail, (load0, os.getloadavg()[0]))
    (scratch / f"run-{phase}.json").write_text(json.dumps(run_summary(run)), encoding="utf-8")
    return run


def run_summary(run: WorkloadRun) -> dict[str, Any]:
    """What :func:`load_run` needs besides the records (``run-PHASE.json`` beside them)."""
    return {"workload": asdict(run.workload), "phase": run.phase, "returncode": run.returncode, "wall_s": run.wall_s,
            "cpu_s": run.cpu_s, "root_pid": run.root_pid, "stderr_tail": run.stderr_tail,
            "load_average": list(run.load_average)}


def load_runs(scratch_root: Path) -> list[WorkloadRun]:
    """Every run kept under a scratch directory of :func:`bench.timing.compile.measure` (``--keep``), in the
    order they ran."""
    runs = []
    for path in scratch_root.glob("*/run-*.json"):
        meta = json.loads(path.read_text(encoding="utf-8"))
        workload = Workload(**dict(meta["workload"], argv=tuple(meta["workload"]["argv"])))
        records = [dict(r, workload=workload.name, phase=meta["phase"])
                   for r in compile_events.read_records(path.parent / f"events-{meta['phase']}")]
        runs.append(WorkloadRun(workload, meta["phase"], meta["returncode"], meta["wall_s"], meta["cpu_s"],
                                meta["root_pid"], records, meta["stderr_tail"], tuple(meta["load_average"])))
    return sorted(runs, key=lambda r: min((x.get("unix_s", 0.0) for x in r.records), default=0.0))
