"""The phase switch of the tests that run the readable trot controller beside the compiled one, step by step."""

from __future__ import annotations

from plant import gait
from plant import gait_fast as gf


def switch_phases_if_due(sched, phase, t, x_ref, cs_ref, x_fast, cs_fast, husky, params, body, prm):
    """Start the phase of ``sched`` in effect at ``t`` [s] on both controllers if it is not ``phase`` (the one in
    effect so far; None before the first): the walking speed 0.5 m/s in walking phases, 0 standing. Returns the
    phase in effect."""
    p = sched.phase_at(t + 1e-9)
    if p != phase:
        cs_ref[gf.C_VREF] = cs_fast[gf.C_VREF] = 0.0 if p < 0 else 0.5
        t1 = sched.phase_end_s(p)
        gait.switch_phase(x_ref, cs_ref, sched.stance_mask(p), t, t1, husky.hip_offsets, params, husky)
        gf.switch_phase(x_fast, cs_fast, sched.stance_mask(p), t, t1, body, prm)
    return p
