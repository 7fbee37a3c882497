"""What an enforcer costs: fair replay timing, timing budgets, compiled kernel timing, scaling, the plant step.

* :mod:`bench.timing.replay`: one run's observations fed to every enforcer, interleaved (``grfbench time``);
* :mod:`bench.timing.budgets`: the budgets of ``bench/timing/budgets.toml`` checked against replayed times;
* :mod:`bench.timing.kernel_loops`: each compiled enforcer step timed call by call inside one compiled loop;
* :mod:`bench.timing.kernel_layers`: kernel, solver-internal and Python-call times on the same observations;
* :mod:`bench.timing.kernel_tables`: the tables of ``grfbench time --kernel``;
* :mod:`bench.timing.scaling`: cost against constraint rows and MPC horizon (``grfbench scale``);
* :mod:`bench.timing.plant_step`: the plant step's speed, ``python -m bench.timing.plant_step``.
"""
