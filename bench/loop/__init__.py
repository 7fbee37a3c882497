"""The closed loop: one plant, the shared trot controller and one enforcer; one log row per control step.

Read from the top: :mod:`bench.loop.run` (``run()``, also ``bench.run``: set up, loop, build the log, summarize).

* :mod:`bench.loop.plan`: setting a run up (:class:`~bench.loop.plan.RunPlan`, the run context);
* :mod:`bench.loop.buffers`: the flat buffers' layouts (log row, observation, run context) and the log buffers;
* :mod:`bench.loop.seam`: the plant seam, the public interface every plant backend implements, and its registry;
* :mod:`bench.loop.kernels_fast`, :mod:`bench.loop.falls`: the compiled building blocks every plant's step calls
  (observation and log row, contact columns, phase switch; the fall test and its message);
* :mod:`bench.loop.hrom`, :mod:`bench.loop.mujoco`: the two plants behind the seam;
* :mod:`bench.loop.observation`: the enforcer's :class:`~governors.base.Observation` of a control step;
* :mod:`bench.loop.actions`: the scenario's events as actions at their control steps;
* :mod:`bench.loop.log`: the log DataFrame and the TIP rows computed after the loop;
* :mod:`bench.loop.result`: :class:`~bench.loop.result.Result`;
* :mod:`bench.loop.enforcers`: the ``NAME`` / ``NAME:SOLVER`` labels a run is given, their options, the defaults.
"""
