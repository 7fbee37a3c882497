"""Inputs of the kernel-timing tests (bench/timing/kernel_*.py): observations on which the rows bind, and
enforcers built from their command-line labels (``NAME`` or ``NAME:SOLVER``)."""

from __future__ import annotations

import functools

import governors
from bench.timing.replay import synthetic_observations

# mu_s = 0.05: the friction rows bind on most steps, so the active sets and the recovery do work
OBS = synthetic_observations(400, mu_s=0.05)


def make_enforcer(label: str):
    """A fresh enforcer for ``label`` (``"qp:gi_numba"``: :func:`governors.make` ``("qp", solver="gi_numba")``)."""
    name, _, solver = label.partition(":")
    return governors.make(name, **({"solver": solver} if solver else {}))


def enforcer_factory(label: str):
    """A factory of fresh enforcers for ``label`` (what the timing functions take)."""
    return functools.partial(make_enforcer, label)
