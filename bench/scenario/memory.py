"""The memory bound on ``run.n_steps``: a run's log is preallocated, so a scenario must fit in this machine's memory.

Checked when a scenario is validated (:func:`bench.scenario.validate.scenario_fields`), so that ``--validate``
and every command refuse a run too long for the machine up front, naming ``run.n_steps`` and the largest value
that fits, instead of failing on allocation (docs/benchmark.md, "Corrupt or hostile inputs").
"""

from __future__ import annotations

import os

from plant.exceptions import ScenarioError

LOG_BYTES_PER_ROW = 3400
"""Peak memory of one control step of a run [bytes]: the preallocated log arrays, the log table built
from them and the recorded observations of a timed run (measured with tracemalloc on the short
scenario with the ERG: 2.2 kB without observations, 3.2 kB with them, since the log holds the foot
positions)."""


def available_memory_bytes() -> int:
    """Memory a run may use [bytes]: ``MemAvailable`` of /proc/meminfo on Linux, else the physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 1 << 34  # 16 GiB when the platform says nothing


def check_log_fits(source: str, n_steps: int, stand_time_s: float, step_time_s: float, control_dt_s: float) -> None:
    """Refuse a run whose preallocated log would not fit in the memory available.

    Parameters
    ----------
    source : str
        The scenario file (for the message).
    n_steps : int
        Walking steps (``run.n_steps``).
    stand_time_s, step_time_s : float
        The gait's standing phase and trot step [s].
    control_dt_s : float
        The control period [s]: one log row each.

    Raises
    ------
    ScenarioError
        Naming ``run.n_steps`` and the largest number of steps that fits.
    """
    rows_per_step = step_time_s / control_dt_s
    n_rows = (stand_time_s + n_steps * step_time_s) / control_dt_s
    memory = available_memory_bytes()
    if n_rows * LOG_BYTES_PER_ROW > memory:
        most = max(0, int((memory / LOG_BYTES_PER_ROW - stand_time_s / control_dt_s) / rows_per_step))
        raise ScenarioError(
            source, "run.n_steps", n_steps,
            f"an integer from 1 to {most} on this machine: the run's log is preallocated, "
            f"{LOG_BYTES_PER_ROW} bytes per control step x {rows_per_step:.0f} control steps per trot step "
            f"must fit in the {memory / 1e9:.1f} GB of memory available")
