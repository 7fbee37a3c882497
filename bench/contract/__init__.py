"""The enforcer contract as library code, runnable on any enforcer (``grfbench check-enforcer``, docs/plugins.md).

:mod:`bench.contract.checks` holds the checks (each returns a :class:`~bench.contract.checks.CheckResult` row) and
:func:`~bench.contract.checks.run_contract`; :mod:`bench.contract.hostile` the hostile observations. The folder sits
after ``bench.timing`` in the data flow (tests/contracts/test_layers.py): it drives enforcers over observations made
by :func:`bench.timing.replay.synthetic_observations`, and only the command line uses it.
"""
