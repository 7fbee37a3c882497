"""Helpers shared by several test modules, one module per kind (fixtures live in ``conftest.py`` files):

* :mod:`~tests.support.logs`: synthetic closed-loop logs, summaries and report inputs;
* :mod:`~tests.support.states`: random plant states and rotations;
* :mod:`~tests.support.acceptance`: the closed-loop acceptance bounds of a walking run;
* :mod:`~tests.support.cli_fakes`: the CLI's fake harness and the check of a one-line error;
* :mod:`~tests.support.kernels`: inputs of the kernel-timing tests;
* :mod:`~tests.support.sources`: a copy of the fingerprinted sources;
* :mod:`~tests.support.modules`: throw-away modules for the guarded imports;
* :mod:`~tests.support.kkt`: the KKT conditions of a QP in standard form;
* :mod:`~tests.support.qp_observations`, :mod:`~tests.support.qp_backends`: the force-distribution QP written out,
  and driving a QP backend through ``setup``/``solve``;
* :mod:`~tests.support.mpc_observations`, :mod:`~tests.support.mpc_backends`: the same for the MPC.
"""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The checkout's root: the directory that holds ``pyproject.toml``, ``bench/`` and ``tests/``."""
