"""Fixtures of the timing tests."""

from __future__ import annotations

import pytest

from bench.timing import kernel_loops as kernels
from tests.support.kernels import OBS


@pytest.fixture(scope="module")
def arrays():
    """:data:`tests.support.kernels.OBS` packed into the compiled loops' row arrays."""
    return kernels.pack_observations(OBS)
