"""The closed loop: one plant, the shared trot controller and one enforcer; one log row per control step.

* :mod:`bench.loop.run`: :func:`~bench.loop.run.run` (also ``bench.run``), its buffers, kernels and log;
* :mod:`bench.loop.mujoco`: the MuJoCo plant behind the loop's plant seam;
* :mod:`bench.loop.enforcers`: the ``NAME`` / ``NAME:SOLVER`` labels a run is given, their options, the defaults.
"""
