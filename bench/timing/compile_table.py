"""The tables of :mod:`bench.timing.compile`: per kernel and signature, per command, as Markdown and CSV.

Times come from the records of :mod:`bench.timing.compile_events`. A kernel's self time excludes the compiles
nested in it (its callees) and the cache saves and loads inside it; its inclusive time does not. Summing self
times over a command counts each second once. Where a kernel compiles in several commands (each command ran on
its own empty cache), its row gives the median over those compiles. CPU seconds are the compiling thread's
(``time.thread_time``): on a loaded machine the wall seconds grow, the CPU seconds much less.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, fields
from typing import Any, Iterable, Sequence

from bench.timing.compile_workloads import WorkloadRun

FIRST, AGAIN = "first", "again"
"""The two runs of a workload: on an empty cache, then on the cache the first left."""


@dataclass(frozen=True)
class KernelRow:
    """One kernel and signature over every first run that compiled it (times in s, medians over those compiles).

    ``llvm_cpu_s`` is the part of the self CPU time spent in LLVM. ``at_import`` names the modules whose import
    compiled it ('' when only a first call did); ``commands`` the workloads that compiled it; ``compiles`` how many
    times it compiled in all (pool workers each count).
    """

    kernel: str
    signature: str
    signature_short: str
    project: bool
    self_cpu_s: float
    inclusive_cpu_s: float
    self_wall_s: float
    inclusive_wall_s: float
    llvm_cpu_s: float
    compiles: int
    at_import: str
    at_first_call: bool
    commands: str
    trigger: str


@dataclass(frozen=True)
class CommandRow:
    """One workload: both runs' wall and CPU time, and what its first run spent in numba [s].

    ``compile_*`` sums the compiles' self times over every process of the first run (``llvm_cpu_s`` the part
    in LLVM, nan for records without it); ``import_cpu_s`` is the
    part compiled during an import; ``init_cpu_s`` numba's one-time set-up of each process; ``save_cpu_s``
    writing the cache; ``again_load_cpu_s`` reading it in the second run. ``kernels`` counts the project's
    distinct kernels and signatures compiled, ``compiles`` every compile (numba's own implementations and
    repeats in other processes included), ``repeated`` the compiles of a project kernel and signature that
    another process of the same run had compiled already; ``again_compiles`` the compiles of the second run
    (0 when the cache works).
    """

    command: str
    description: str
    status: str
    first_wall_s: float
    again_wall_s: float
    first_cpu_s: float
    again_cpu_s: float
    compile_cpu_s: float
    compile_wall_s: float
    llvm_cpu_s: float
    import_cpu_s: float
    init_cpu_s: float
    save_cpu_s: float
    again_load_cpu_s: float
    kernels: int
    compiles: int
    processes: int
    repeated: int
    again_compiles: int


def is_project(kernel: str, packages: Sequence[str]) -> bool:
    """True for a kernel of the project's packages (not numba's own overload implementations)."""
    return kernel.split(".", 1)[0] in set(packages)


def _of(runs: Iterable[WorkloadRun], phase: str, kind: str) -> list[dict[str, Any]]:
    return [r for run in runs if run.phase == phase for r in run.records if r.get("kind") == kind]


def _median(values: list[float]) -> float:
    return float(statistics.median(values)) if values else float("nan")


def needed_by(names: Iterable[str], every: Sequence[str]) -> str:
    """The workloads named, in ``every``'s order; a group ``run:*`` when it holds every ``run:...`` there,
    ``all`` when it is every workload."""
    present = [n for n in every if n in set(names)]
    if len(present) == len(every) and len(every) > 1:
        return "all"
    groups: dict[str, list[str]] = defaultdict(list)
    for name in every:
        if ":" in name:
            groups[name.split(":", 1)[0]].append(name)
    out: list[str] = []
    for name in present:
        group = name.split(":", 1)[0] if ":" in name else ""
        if group and len(groups[group]) > 1 and all(g in present for g in groups[group]):
            if f"{group}:*" not in out:
                out.append(f"{group}:*")
        else:
            out.append(name)
    return ", ".join(out)


def kernel_rows(runs: Sequence[WorkloadRun], packages: Sequence[str]) -> list[KernelRow]:
    """Every kernel and signature compiled in a first run, the slowest (self CPU) first."""
    every = list(dict.fromkeys(run.workload.name for run in runs))
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for record in _of(runs, FIRST, "compile"):
        groups[(record["kernel"], record["signature"])].append(record)
    rows = []
    for (kernel, signature), records in groups.items():
        imported = sorted({r["imported"] for r in records if r.get("imported")})
        rows.append(KernelRow(
            kernel=kernel, signature=signature, signature_short=records[0].get("signature_short", signature),
            project=is_project(kernel, packages),
            self_cpu_s=_median([r["self_cpu_s"] for r in records]),
            inclusive_cpu_s=_median([r["cpu_s"] for r in records]),
            self_wall_s=_median([r["self_wall_s"] for r in records]),
            inclusive_wall_s=_median([r["wall_s"] for r in records]),
            llvm_cpu_s=_median([r.get("llvm_cpu_s", float("nan")) for r in records]),
            compiles=len(records), at_import="; ".join(imported),
            at_first_call=any(not r.get("imported") for r in records),
            commands=needed_by({r["workload"] for r in records}, every),
            trigger=Counter(r.get("trigger", "") for r in records).most_common(1)[0][0]))
    return sorted(rows, key=lambda row: (-row.self_cpu_s, row.kernel, row.signature))


def _sum(records: Iterable[dict[str, Any]], key: str) -> float:
    return float(sum(r[key] for r in records))


def command_row(first: WorkloadRun, again: WorkloadRun | None, packages: Sequence[str]) -> CommandRow:
    """The totals of one workload's two runs (``again`` None: not run again)."""
    compiles = _of([first], FIRST, "compile")
    project = [r for r in compiles if is_project(r["kernel"], packages)]
    seen: set[tuple[str, str]] = set()
    repeated = 0
    for record in sorted(project, key=lambda r: r.get("unix_s", 0.0)):
        key = (record["kernel"], record["signature"])
        repeated += key in seen
        seen.add(key)
    status = "ok" if first.ok and (again is None or again.ok) else \
        f"exit {first.returncode}" + ("" if again is None else f" / {again.returncode}")
    nan = float("nan")
    return CommandRow(
        command=first.workload.name, description=first.workload.description, status=status,
        first_wall_s=first.wall_s, again_wall_s=again.wall_s if again else nan,
        first_cpu_s=first.cpu_s, again_cpu_s=again.cpu_s if again else nan,
        compile_cpu_s=_sum(compiles, "self_cpu_s"), compile_wall_s=_sum(compiles, "self_wall_s"),
        llvm_cpu_s=float(sum(r.get("llvm_cpu_s", float("nan")) for r in compiles)),
        import_cpu_s=_sum((r for r in compiles if r.get("imported")), "self_cpu_s"),
        init_cpu_s=_sum(_of([first], FIRST, "init"), "self_cpu_s"),
        save_cpu_s=_sum(_of([first], FIRST, "save"), "self_cpu_s"),
        again_load_cpu_s=_sum(_of([again], AGAIN, "load"), "self_cpu_s") if again else nan,
        kernels=len(seen), compiles=len(compiles), processes=len({r["pid"] for r in compiles}),
        repeated=repeated, again_compiles=len(_of([again], AGAIN, "compile")) if again else 0)


def command_rows(runs: Sequence[WorkloadRun], packages: Sequence[str]) -> list[CommandRow]:
    """One row per workload, in the order run."""
    firsts = [run for run in runs if run.phase == FIRST]
    agains = {run.workload.name: run for run in runs if run.phase == AGAIN}
    return [command_row(run, agains.get(run.workload.name), packages) for run in firsts]


# ------------------------------------------------------------------ text
def to_csv(rows: Sequence[Any]) -> str:
    """Rows of one dataclass as CSV text (floats with 4 decimals)."""
    if not rows:
        return ""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([f.name for f in fields(rows[0])])
    for row in rows:
        writer.writerow([f"{v:.4f}" if isinstance(v, float) else v for v in asdict(row).values()])
    return buffer.getvalue()


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub Markdown table; floats with 1 decimal, ``|`` in cells escaped."""
    def cell(value: Any) -> str:
        text = "nan" if isinstance(value, float) and value != value else (
            f"{value:.1f}" if isinstance(value, float) else str(value))
        return text.replace("|", "\\|")

    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


COMMAND_HEADERS = ("command", "first run s", "again s", "first CPU s", "compile CPU s", "compile wall s",
                   "of it LLVM CPU s", "of it at import CPU s", "numba set-up CPU s", "cache save CPU s",
                   "cache load CPU s (again)", "kernels", "compiles", "processes", "repeated", "compiles again",
                   "status")


def commands_markdown(rows: Sequence[CommandRow]) -> str:
    """The per-command table."""
    return markdown_table(COMMAND_HEADERS, [
        (f"`{r.command}`", r.first_wall_s, r.again_wall_s, r.first_cpu_s, r.compile_cpu_s, r.compile_wall_s,
         r.llvm_cpu_s, r.import_cpu_s, r.init_cpu_s, r.save_cpu_s, r.again_load_cpu_s, r.kernels, r.compiles,
         r.processes, r.repeated, r.again_compiles, r.status) for r in rows])


KERNEL_HEADERS = ("kernel", "signature", "self CPU s", "of it LLVM", "incl. CPU s", "self wall s", "incl. wall s",
                  "compiled", "compiles", "needed by")


def _when(row: KernelRow) -> str:
    parts = [f"import of {row.at_import}"] if row.at_import else []
    return " / ".join(parts + (["first call"] if row.at_first_call else []))


def kernels_markdown(rows: Sequence[KernelRow], limit: int | None = None) -> str:
    """The per-kernel table of the project's kernels (``limit``: the slowest only)."""
    chosen = [r for r in rows if r.project][:limit]
    return markdown_table(KERNEL_HEADERS, [
        (f"`{r.kernel}`", f"`{r.signature_short}`", r.self_cpu_s, r.llvm_cpu_s, r.inclusive_cpu_s, r.self_wall_s,
         r.inclusive_wall_s, _when(r), r.compiles, r.commands) for r in chosen])


def numba_internal_line(rows: Sequence[KernelRow]) -> str:
    """One sentence on the compiles of numba's own implementations (nested in the project's kernels)."""
    internal = [r for r in rows if not r.project]
    total = sum(r.self_cpu_s * r.compiles for r in internal)
    return (f"numba's own implementations (overloads of builtins and NumPy functions, compiled inside the project's "
            f"kernels and counted in their inclusive times): {len(internal)} kernels and signatures, "
            f"{sum(r.compiles for r in internal)} compiles, {total:.1f} s of self CPU in all.")
