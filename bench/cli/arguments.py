"""The grfbench command grammar (argparse): every verb, its options and their defaults.

Shared by the command line (:mod:`bench.cli.main`) and by ``grfbench reproduce`` (:mod:`bench.repro.reproduce`),
which parses the commands of ``reports/manifest.toml`` exactly as the command line would.
"""

from __future__ import annotations

import argparse
import re

from bench.report import animate as _animate
from bench.timing import replay as _replay
from plant.exceptions import GrfbenchError, InputError


class UsageError(GrfbenchError):
    """Bad command-line syntax (argparse's complaints, as one line)."""


NEGATIVE_NUMBER = re.compile(r"^-(\.?\d|(inf|infinity|nan)$)", re.IGNORECASE)
r"""What argparse takes for a negative number, a value and not an option: ``-`` then a digit or ``.digit``
(``-1``, ``-.5``, ``-1e300``, ``-2.5E-3``, a list ``-5,10``), or ``-inf`` / ``-nan`` (refused later by the range
checks with a message naming the option). Python 3.11's own pattern (``^-\d+$|^-\d*\.\d+$``) misses scientific
notation, so ``--t0 -1e300`` was read as a missing value; no grfbench option starts with ``-`` and a digit."""


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER  # argparse's hook (3.11 to 3.13): a value, not an option

    def error(self, message: str):  # one line, no usage dump; the CLI's main() turns it into status 2
        raise UsageError(f"{message} (see `{self.prog} --help`)")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every grfbench verb; its errors raise :class:`UsageError` (one line)."""
    parser = _Parser(prog="grfbench", description="Friction-constraint enforcers on a trotting quadruped: run, "
                     "compare, time, sweep, robust, report, animate, reproduce.")
    parser.add_argument("-q", "--quiet", action="store_true", help=QUIET_HELP)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="scenarios, enforcers available here, solvers for qp and mpc")
    _add_comparison(sub, "run", "one closed-loop run of one enforcer", one_enforcer=True)
    _add_comparison(sub, "compare", "every enforcer on one scenario, fair replay timing, report", one_enforcer=False)
    for add_verb in (_add_time, _add_scale, _add_sweep, _add_robust, _add_report, _add_animate, _add_reproduce,
                     _add_export_qp, _add_qpbenchmark,
                     _add_check_enforcer):
        add_verb(sub)
    return parser


QUIET_HELP = "no phase lines or progress bars on stderr (errors and warnings are still printed)"


def _add_quiet(p: argparse.ArgumentParser) -> None:
    """``-q``/``--quiet`` after a long verb too (``grfbench compare -q ...``); the global one before the verb
    keeps working (``SUPPRESS``: the verb's parser does not reset it)."""
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=QUIET_HELP)


def is_quiet(args: argparse.Namespace) -> bool:
    """Whether ``-q`` was given, before or after the verb."""
    return bool(getattr(args, "quiet", False))


# ---------------------------------------------------------------- option groups shared by several verbs
def _add_common(p: argparse.ArgumentParser, *, enforcers: bool = True) -> None:
    """``--scenario``, ``--set``, ``--option`` and (with ``enforcers``) ``--enforcers``."""
    p.add_argument("--scenario", required=True, help="scenario name (see `grfbench list`) or path to a .toml file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override, dotted key (repeatable)")
    p.add_argument("--option", action="append", default=[], metavar="ENFORCER.KEY=VALUE",
                   help="enforcer option (repeatable)")
    if enforcers:
        p.add_argument("--enforcers", default=None, help="comma-separated enforcers, NAME or NAME:SOLVER (default: "
                       "every available enforcer plus the fastest qp and mpc backends, see DEFAULT_COMPARISON)")


def _add_replay_options(p: argparse.ArgumentParser) -> None:
    """``--repetitions``, ``--observations``, ``--block-size`` of the replay timing."""
    p.add_argument("--repetitions", type=int, default=_replay.DEFAULT_REPETITIONS,
                   help="replay passes over the sequence (default %(default)s)")
    p.add_argument("--observations", type=int, default=_replay.DEFAULT_MAX_OBSERVATIONS,
                   help="cap on the replayed sequence, evenly subsampled (default %(default)s)")
    p.add_argument("--block-size", type=int, default=_replay.DEFAULT_BLOCK_SIZE,
                   help="observations per interleaving block (default %(default)s)")


def _add_output_options(p: argparse.ArgumentParser, *, logs: bool = True) -> None:
    """``--no-logs`` (with ``logs``) and ``--no-figures``."""
    if logs:
        p.add_argument("--no-logs", action="store_true", help="do not keep logs/*.parquet (~35 MB per enforcer on "
                       "the paper scenario); `grfbench report` then cannot redraw the log figures, nor "
                       "`grfbench animate` draw the runs")
    p.add_argument("--no-figures", action="store_true",
                   help="skip the figures (draw them later with `grfbench report DIR`)")


# ---------------------------------------------------------------- one function per verb
def _add_comparison(sub, name: str, help_text: str, *, one_enforcer: bool) -> None:
    """``run`` (one enforcer, replay timing on request) and ``compare`` (many, replay timing by default):
    both are :func:`bench.runs.compare.run_comparison`."""
    p = sub.add_parser(name, help=help_text)
    _add_quiet(p)
    _add_common(p, enforcers=not one_enforcer)
    if one_enforcer:
        p.add_argument("--enforcer", required=True, help="NAME or NAME:SOLVER")
        p.add_argument("--out", required=True, help="output directory")
        p.add_argument("--timing", action="store_true", help="also replay-time the enforcer")
    else:
        p.add_argument("--out", required=True, help="output directory (replaced atomically)")
        p.add_argument("--no-timing", action="store_true", help="skip the replay timing")
    _add_output_options(p)
    _add_replay_options(p)


def _add_time(sub) -> None:
    """``time``: the replay timing alone; ``--kernel``: the compiled steps (:mod:`bench.runs.kernel`)."""
    p = sub.add_parser("time", help="fair replay timing only; --kernel: the compiled steps without Python too")
    _add_quiet(p)
    _add_common(p)
    p.add_argument("--record-with", default=None,
                   help="enforcer whose run is recorded (default: erg if timed, else the first)")
    p.add_argument("--out", default=None, help="optional output directory for timing.csv (with --kernel: "
                   "kernel.csv, the other tables, report.md)")
    p.add_argument("--kernel", action="store_true", help="embedded cost: each compiled enforcer step timed inside a "
                   "compiled loop, beside the solver-internal and Python-call times, the build/solve split, the "
                   "worst case (docs/benchmark.md)")
    p.add_argument("--run-observations", type=int, default=None, help="with --kernel: cap on the observations of "
                   "the per-run pass (counts, split, solver-internal times; default: the whole run)")
    p.add_argument("--budgets", default=None, metavar="TIER",
                   help="check a tier of the budgets file (exit 1 on failure)")
    p.add_argument("--budgets-file", default=None,
                   help="budgets TOML (default: the packaged bench/timing/budgets.toml)")
    _add_replay_options(p)


def _add_scale(sub) -> None:
    """``scale``: the embedded cost against the problem size."""
    p = sub.add_parser("scale", help="embedded cost against problem size: pyramid faces (constraint rows) and "
                       "MPC horizon")
    _add_quiet(p)
    _add_common(p)
    p.add_argument("--out", required=True, help="output directory (replaced atomically): scaling.csv, fits.csv, "
                   "consistency.csv, figures, report.md")
    p.add_argument("--mpc-enforcers", default="mpc:gi_numba,mpc,mpc:qpoases", help="MPC backends of the horizon "
                   "axis (default %(default)s; those not available here are refused)")
    p.add_argument("--horizons", default="5,10,20,40", help="MPC horizons N, comma-separated (default %(default)s)")
    p.add_argument("--repetitions", type=int, default=3,
                   help="passes over the sequence per configuration (default %(default)s)")
    p.add_argument("--observations", type=int, default=1000,
                   help="cap on the replayed sequence, evenly subsampled (default %(default)s)")
    p.add_argument("--block-size", type=int, default=_replay.DEFAULT_BLOCK_SIZE,
                   help="observations per interleaving block (default %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")


def _add_sweep(sub) -> None:
    """``sweep``: closed-loop runs over a grid (:mod:`bench.runs.sweep`)."""
    p = sub.add_parser("sweep", help="closed-loop runs over a parameter grid (process pool, resumable)")
    _add_quiet(p)
    _add_common(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=START:STOP:STEP",
                   help="swept parameter, or KEY=V1,V2,...")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default %(default)s)")
    p.add_argument("--out", required=True, help="output directory (finished cases are kept and skipped on rerun)")
    _add_output_options(p, logs=False)


def _add_robust(sub) -> None:
    """``robust``: a robustness map (:mod:`bench.runs.robust`)."""
    p = sub.add_parser("robust", help="robustness map: success rates with 95 %% intervals over randomised trials "
                       "on one or two varied keys (serial, --jobs, Dask; resumable)")
    _add_quiet(p)
    _add_common(p)
    p.add_argument("--vary", action="append", required=True, metavar="KEY=START:STOP:STEP",
                   help="varied scenario key, or KEY=V1,V2,... (once: a curve; twice: a map)")
    p.add_argument("--trials", type=int, required=True, help="randomised trials per cell and enforcer (what a trial "
                   "draws: the scenario's [randomize] table)")
    p.add_argument("--seed", type=int, default=None, help="seed of every trial's draws (default 0)")
    p.add_argument("--success", default=None, metavar="EXPR",
                   help="success beyond not falling, e.g. 'sliding_distance_m < 0.05'")
    p.add_argument("--jobs", type=int, default=None, help="local worker processes (default 1: serial); with "
                   "--dask local, the LocalCluster's workers")
    p.add_argument("--dask", default=None, metavar="local|ADDRESS", help="run on Dask: 'local' starts a "
                   "LocalCluster here, tcp://HOST:PORT submits to a running scheduler (`dask scheduler`, "
                   "`dask worker ADDRESS`)")
    p.add_argument("--batch", type=int, default=None, help="trials per task (default: about 0.5 s of work per task)")
    p.add_argument("--out", required=True, help="output directory (finished trials are kept and skipped on rerun)")
    _add_output_options(p, logs=False)


def _add_report(sub) -> None:
    """``report``: redraw a result directory's report."""
    p = sub.add_parser("report", help="regenerate report.md, figures and summary.tex of a result directory")
    p.add_argument("dir", help="a directory written by compare, run or sweep")


def _add_animate(sub) -> None:
    """``animate``: a side-by-side animation of a result's runs (:mod:`bench.report.animate`)."""
    p = sub.add_parser("animate", help="side-by-side animation (GIF, or MP4 with ffmpeg) of a result's logged runs")
    _add_quiet(p)
    p.add_argument("dir", help="a result directory written by compare or run (with logs/)")
    p.add_argument("--enforcers", default=None,
                   help="comma-separated enforcer labels, one panel each (default: every logged run)")
    p.add_argument("--t0", type=float, default=None,
                   help="start of the window [s of simulation time] (default: the log's start)")
    p.add_argument("--t1", type=float, default=None, help="end of the window [s] (default: the log's end)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="playback speed: 1 real time, 0.5 half speed (default %(default)s)")
    p.add_argument("--fps", type=int, default=_animate.DEFAULT_FPS, help="frames per second (default %(default)s)")
    p.add_argument("--dpi", type=int, default=_animate.DEFAULT_DPI,
                   help="pixels per inch: a panel is 2.9 in wide (default %(default)s)")
    p.add_argument("--format", choices=_animate.FORMATS, default=None,
                   help="gif (default) or mp4 (needs ffmpeg, else GIF with a note)")
    p.add_argument("--out", default=None, help="output file (default: DIR/animation.gif)")


def _add_reproduce(sub) -> None:
    """``reproduce``: rerun the stale committed results (:mod:`bench.repro.reproduce`)."""
    p = sub.add_parser("reproduce", help="rerun the committed results of reports/manifest.toml whose fingerprint "
                       "is stale; --check only lists them")
    _add_quiet(p)
    p.add_argument("--only", action="extend", nargs="+", default=[], metavar="NAME",
                   help="only these results of the manifest (repeatable)")
    p.add_argument("--jobs", type=int, default=1, help="commands run at once (default %(default)s; more than 1 "
                   "perturbs the replay timing)")
    p.add_argument("--manifest", default=None, help="manifest file (default: reports/manifest.toml of the source tree)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--force", action="store_true", help="rerun current results too")
    mode.add_argument("--check", action="store_true", help="run nothing: list stale results, exit 1 if any")


def _add_export_qp(sub) -> None:
    """``export-qp``: the QPs of a closed-loop run as a qpbenchmark Parquet test set (:mod:`bench.runs.export_qp`)."""
    p = sub.add_parser("export-qp", help="write the QPs the qp (or mpc) enforcer solves in its closed loop as a "
                       "qpbenchmark ParquetTestSet file")
    _add_qp_source(p, "qp, qp:SOLVER, mpc or mpc:SOLVER: drives the loop and its QPs are exported",
                   1, "export every Nth walking control step (default %(default)s)",
                   "the .parquet file to write (replaced atomically)")


def _add_qpbenchmark(sub) -> None:
    """``qpbenchmark``: the exported force QPs run through qpbenchmark, one result directory
    (:mod:`bench.runs.qpbench`)."""
    p = sub.add_parser("qpbenchmark", help="export the qp enforcer's closed-loop QPs and benchmark them with "
                       "qpbenchmark (needs the qpbench extra); result directory")
    _add_qp_source(p, "qp or qp:SOLVER: drives the loop, its QPs are benchmarked", None,
                   "benchmark every Nth walking control step (default: bench.runs.qpbench.DEFAULT_EVERY = 200, from "
                   "the time budget)", "output directory (replaced atomically)")


def _add_qp_source(p, enforcer_help: str, every_default: int | None, every_help: str, out_help: str) -> None:
    """The options ``export-qp`` and ``qpbenchmark`` share: the scenario, the enforcer whose closed loop's QPs are
    taken, which steps (``--every``, ``--max-problems``) and ``--out``."""
    _add_quiet(p)
    _add_common(p, enforcers=False)
    p.add_argument("--enforcer", default="qp", help=f"{enforcer_help} (default %(default)s)")
    p.add_argument("--every", type=int, default=every_default, help=every_help)
    p.add_argument("--max-problems", type=int, default=None, help="at most this many problems (default: all due)")
    p.add_argument("--out", required=True, help=out_help)


def _add_check_enforcer(sub) -> None:
    """``check-enforcer``: the enforcer contract on one enforcer (:mod:`bench.contract`, docs/plugins.md)."""
    p = sub.add_parser("check-enforcer", help="run the enforcer contract on one enforcer (a registered or plugin "
                       "name, NAME:SOLVER, or module:Class); exit 0 all pass, 1 a check failed")
    _add_quiet(p)
    p.add_argument("name", metavar="NAME", help="the enforcer: a name of `grfbench list`, NAME:SOLVER, or module:Class")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the enforcer (repeatable), e.g. --option alpha_r=50")


def check_counts(args) -> None:
    """Refuse a count option (``--repetitions``, ``--observations``, ``--block-size``, ``--jobs``,
    ``--run-observations``, ``--trials``, ``--batch``) below 1."""
    for name in ("repetitions", "observations", "block_size", "jobs", "run_observations", "trials", "batch"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise InputError(f"--{name.replace('_', '-')}", value, "an integer >= 1")


HORIZONS_ALLOWED = "distinct comma-separated integers >= 1, e.g. 5,10,20,40"
"""What ``scale --horizons`` takes."""


def parse_horizons(text: str) -> list[int]:
    """``scale --horizons 5,10,20``: the MPC horizons, distinct integers >= 1, in the order given.

    Raises
    ------
    InputError
        Naming ``--horizons``: not integers, one below 1, or one given twice (duplicated rows, a fit over fewer sizes).
    """
    try:
        horizons = [int(item) for item in str(text).split(",")]
    except ValueError:
        raise InputError("--horizons", text, HORIZONS_ALLOWED) from None
    if not horizons or min(horizons) < 1:
        raise InputError("--horizons", text, HORIZONS_ALLOWED)
    repeated = sorted({h for h in horizons if horizons.count(h) > 1})
    if repeated:
        raise InputError("--horizons", text, f"{HORIZONS_ALLOWED} ({', '.join(map(str, repeated))} repeats)")
    return horizons
