"""Parameter dataclasses: the documented defaults (docs/design.md section 5) and clear errors on bad values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant import GroundParams, HuskyParams, InputError
from plant.params import as_dict


def test_husky_defaults():
    h = HuskyParams()
    assert h.mass == 4.3
    np.testing.assert_allclose(h.inertia, 4.3 / 12 * np.array([0.2**2 + 0.2**2, 0.4**2 + 0.2**2, 0.4**2 + 0.2**2]))
    np.testing.assert_array_equal(h.hip_offsets, [[0.2, -0.1, 0], [0.2, 0.1, 0], [-0.2, -0.1, 0], [-0.2, 0.1, 0]])
    assert h.leg_length == 0.5
    assert h.weight_N == pytest.approx(4.3 * 9.81)


def test_ground_defaults():
    g = GroundParams()
    assert g.k_gz == 8000.0
    assert g.k_dz == pytest.approx(3 * math.sqrt(8000.0))
    assert g.mu_s == 0.2
    assert g.mu_c == pytest.approx(0.18)
    assert g.mu_v == 0.85
    assert g.v_s == 1e-3
    assert g.v_eps == 0.012
    assert GroundParams(mu_s=0.6).mu_c == pytest.approx(0.54)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mass=0.0), "HuskyParams.mass"),
        (dict(mass=-1.0), "HuskyParams.mass"),
        (dict(mass=float("nan")), "HuskyParams.mass"),
        (dict(mass="heavy"), "HuskyParams.mass"),
        (dict(inertia=[0.1, -0.1, 0.1]), "HuskyParams.inertia"),
        (dict(inertia=[0.1, 0.1]), "HuskyParams.inertia"),
        (dict(inertia=[0.1, 0.1, 1.0]), "HuskyParams.inertia"),  # violates the triangle inequality
        (dict(hip_offsets=np.zeros((3, 3))), "HuskyParams.hip_offsets"),
        (dict(hip_offsets=np.full((4, 3), np.nan)), "HuskyParams.hip_offsets"),
        (dict(leg_length=0.0), "HuskyParams.leg_length"),
    ],
)
def test_bad_husky_values_name_the_field(kwargs, field):
    with pytest.raises(InputError, match=field.replace(".", r"\.")) as info:
        HuskyParams(**kwargs)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mu_s=0.0), "mu_s"),
        (dict(mu_s=-0.2), "mu_s"),
        (dict(mu_s=0.3, mu_c=0.4), "mu_c"),
        (dict(mu_c=0.0), "mu_c"),
        (dict(k_gz=0.0), "k_gz"),
        (dict(k_dz=-1.0), "k_dz"),
        (dict(mu_v=-0.1), "mu_v"),
        (dict(v_s=0.0), "v_s"),
        (dict(v_eps=float("nan")), "v_eps"),
        (dict(v_eps=0.0), "v_eps"),
    ],
)
def test_bad_ground_values_name_the_field(kwargs, field):
    with pytest.raises(InputError, match=f"GroundParams.{field}"):
        GroundParams(**kwargs)


def test_params_are_frozen_and_arrays_read_only():
    h = HuskyParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.mass = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        h.inertia[0] = 1.0
    source = np.array([0.03, 0.05, 0.07])
    h2 = HuskyParams(inertia=source)
    source[0] = 99.0
    assert h2.inertia[0] == 0.03  # copied, not aliased


def test_as_dict_is_plain():
    d = as_dict(HuskyParams())
    assert d["mass"] == 4.3 and isinstance(d["hip_offsets"], list)
