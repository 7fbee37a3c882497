"""What the whole closed loop costs per physics step, as ratios to a bare plant step: ``python -m
bench.timing.loop_ratio``.

In one process, interleaved (each repetition runs every case once, in turn), medians over the repetitions:

* the bare steps: ``HROM.step`` (the checked Python call, a new array back: the figure issue 23 compares against),
  ``HROM.step_into`` (unchecked, in place) and MuJoCo's ``mujoco.mj_step`` (the Python call), each timed call by
  call in blocks of ``--calls``; and ``mj_step`` again from the states the MuJoCo loop itself visits (recorded from a
  ``paper``/``none`` run, each set before its timed call: :func:`run_mujoco_states`), so that the MuJoCo ratio is
  also given against the physics of the loop's own trajectory, not only that of a robot left standing;
* the closed loop of ``paper`` per physics step (the loop's wall time over its physics steps, the enforcer's step
  included) for ``none`` and ``erg`` in both loops (``[run] loop = compiled`` and ``python``), and ``none`` on
  MuJoCo in both.

It prints the table, the ratios against the targets of issue 23 (``paper``/``none`` compiled at most 1.5 times
``HROM.step``, ``paper``/``erg`` at most 1.8 times, the MuJoCo loop at most 1.3 times ``mj_step``) and the CPU.
Nothing here decides a result; the README quotes a run of it with its machine.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

TARGETS = {"paper/none compiled / HROM.step": 1.5, "paper/erg compiled / HROM.step": 1.8,
           "mujoco paper/none compiled / mj_step": 1.3}
"""Issue 23's targets for the ratios [-]."""


@dataclass(frozen=True)
class LoopCase:
    """One closed loop timed: a label, the enforcer and the scenario's overrides."""

    name: str
    enforcer: str
    overrides: dict


CASES = (
    LoopCase("paper/none compiled", "none", {"run.loop": "compiled"}),
    LoopCase("paper/erg compiled", "erg", {"run.loop": "compiled"}),
    LoopCase("paper/none python", "none", {"run.loop": "python"}),
    LoopCase("paper/erg python", "erg", {"run.loop": "python"}),
    LoopCase("mujoco paper/none compiled", "none", {"run.loop": "compiled", "plant.backend": "mujoco"}),
    LoopCase("mujoco paper/none python", "none", {"run.loop": "python", "plant.backend": "mujoco"}),
)


def _median_call_ns(fn, n: int) -> float:
    """Median wall time of ``n`` separate calls of ``fn()`` [ns] (:func:`bench.timing.plant_step.time_calls`)."""
    from bench.timing.plant_step import time_calls

    return float(np.median(time_calls(fn, n)))


def bare_steps():
    """``{name: fn}``: the bare plant steps, each on a standing, loaded state of the paper's robot."""
    import mujoco

    from bench.scenario import load_scenario
    from bench.timing.plant_step import bench_state
    from plant import state as S
    from plant.hrom import HROM
    from plant.mujoco import MujocoPlant

    sc = load_scenario("paper")
    model = HROM(sc.husky, sc.ground, backend="fast")
    x = bench_state(model)
    u = np.zeros(S.INPUT_SIZE)
    out = np.empty(S.STATE_SIZE)
    dt = sc.physics_dt_s
    plant = MujocoPlant(sc.husky, sc.ground, sc.gait, dt, params=sc.mujoco)
    plant.reset(model.standing_state(sc.initial_height_m, preload=sc.preload))
    return {"HROM.step": lambda: model.step(x, u, dt), "HROM.step_into": lambda: model.step_into(x, u, dt, out),
            "mj_step": lambda: mujoco.mj_step(plant.model, plant.data)}


def run_mujoco_states(every_rows: int = 97) -> tuple[object, list[np.ndarray]]:
    """``(plant, states)``: the :class:`plant.mujoco.MujocoPlant` of a ``paper``/``none`` run on MuJoCo (the Python
    loop, the same physics as the compiled one) and MuJoCo's full integration state (``mjSTATE_INTEGRATION``) before
    the physics step of every ``every_rows``-th row: the states the loop's ``mj_step`` calls start from (standing
    on four feet, then two stance pairs with the swing feet in flight and touching down), in the run's proportions,
    for the bare ``mj_step (run's states)``."""
    import dataclasses

    import mujoco

    from bench.loop.enforcers import resolve_enforcer
    from bench.loop.plan import plan_run
    from bench.loop.run import drive
    from bench.scenario import load_scenario

    sc = load_scenario("paper").with_overrides({"plant.backend": "mujoco", "run.loop": "python"})
    plan = plan_run(sc)
    plant, step = plan.plant.plant, plan.plant.step
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    size = mujoco.mj_stateSize(plant.model, spec)
    states: list[np.ndarray] = []

    def recording_step(x, cs, a, row, ctx, logf, obs_next):
        if row % every_rows == 0:
            state = np.empty(size)
            mujoco.mj_getState(plant.model, plant.data, state, spec)
            states.append(state)
        return step(x, cs, a, row, ctx, logf, obs_next)

    drive(dataclasses.replace(plan, plant=dataclasses.replace(plan.plant, step=recording_step)),
          resolve_enforcer("none", None)[0])
    return plant, states


def _time_from_states(plant, states: list[np.ndarray], calls: int) -> np.ndarray:
    """Wall time [ns] of ``calls`` ``mujoco.mj_step`` calls, each from the next of ``states`` (set before the clock
    starts: the step alone is timed, as a Python call like the other bare steps)."""
    import time

    import mujoco

    model, data, spec = plant.model, plant.data, mujoco.mjtState.mjSTATE_INTEGRATION
    clock, step, set_state = time.perf_counter_ns, mujoco.mj_step, mujoco.mj_setState
    out = np.empty(calls)
    for k in range(calls):
        set_state(model, data, states[k % len(states)], spec)
        t0 = clock()
        step(model, data)
        out[k] = clock() - t0
    return out


def measure(repeats: int, calls: int) -> dict[str, float]:
    """Median cost per physics step [us] of every bare step and every loop case (the module's method)."""
    import bench

    steps = bare_steps()
    for fn in steps.values():
        fn()
    run_plant, run_states = run_mujoco_states()
    for case in CASES:  # compile (or load) every kernel and episode before timing
        bench.run("paper", case.enforcer, **{**case.overrides, "run.n_steps": 1})
    names = [*steps, "mj_step (run's states)", *(c.name for c in CASES)]
    samples: dict[str, list[float]] = {name: [] for name in names}
    for _ in range(repeats):
        for name, fn in steps.items():
            samples[name].append(_median_call_ns(fn, calls) / 1e3)
        samples["mj_step (run's states)"].append(float(np.median(_time_from_states(run_plant, run_states, calls)))
                                                 / 1e3)
        for case in CASES:
            result = bench.run("paper", case.enforcer, **case.overrides)
            samples[case.name].append(1e6 / result.summary["loop_steps_per_s"])  # the loop's wall / physics steps
    return {name: float(np.median(values)) for name, values in samples.items()}


def ratios(us: dict[str, float]) -> dict[str, float]:
    """The ratios of :data:`TARGETS` and the Python loop's, from :func:`measure`'s medians."""
    return {
        "paper/none compiled / HROM.step": us["paper/none compiled"] / us["HROM.step"],
        "paper/erg compiled / HROM.step": us["paper/erg compiled"] / us["HROM.step"],
        "mujoco paper/none compiled / mj_step": us["mujoco paper/none compiled"] / us["mj_step"],
        "mujoco paper/none compiled / mj_step (run's states)": (us["mujoco paper/none compiled"]
                                                                / us.get("mj_step (run's states)", float("nan"))),
        "paper/none python / HROM.step": us["paper/none python"] / us["HROM.step"],
        "paper/erg python / HROM.step": us["paper/erg python"] / us["HROM.step"],
        "mujoco paper/none python / mj_step": us["mujoco paper/none python"] / us["mj_step"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.timing.loop_ratio", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=11, help="interleaved repetitions (default 11)")
    parser.add_argument("--calls", type=int, default=5_000, help="timed calls per bare-step block (default 5000)")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.calls < 1:
        parser.error("--repeats and --calls must be >= 1")
    from bench.store.metadata import cpu_name

    us = measure(args.repeats, args.calls)
    print(f"bench.timing.loop_ratio: per physics step, medians of {args.repeats} interleaved repetitions; "
          f"CPU: {cpu_name()}")
    print(f"{'case':<56} {'us per physics step':>20}")
    for name, value in us.items():
        print(f"{name:<56} {value:>20.3f}")
    print(f"{'ratio':<56} {'measured':>10} {'target':>10}")
    for name, value in ratios(us).items():
        target = TARGETS.get(name)
        verdict = "" if target is None else ("  met" if value <= target else "  NOT met")
        print(f"{name:<56} {value:>10.2f} {'' if target is None else f'{target:.2f}':>10}{verdict}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
