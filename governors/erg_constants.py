"""The ERG's tolerances, default gains, status codes and buffer layout, shared by the reference and the
compiled kernel.

:mod:`governors.erg` (the readable update law and the enforcers) and :mod:`governors.erg_fast` (the
compiled kernel) both import this module and nothing of each other's constants, so neither can drift
(docs/erg.md).
"""

from __future__ import annotations

from plant.layout import Layout

from .tip import MAX_ROWS

RANK_RTOL = 1e-9
"""Relative rank tolerance of the violated-row matrix ``C_r`` (singular values / residual norms) [-]."""

RECOVER_MARGIN_N = 1e-9
"""Constraint value the recovery lands on (a hair inside ``h >= 0``, above rounding of ~100 N values) [N]."""

RECOVER_PASSES = 4
"""Min-norm passes the recovery tries before its guaranteed ray step [-]."""

INTERIOR_RTOL = 1e-9
"""The interior point of the recovery needs the CoM strictly inside the support:
``min(d_1, d_2) > INTERIOR_RTOL L`` [-]."""

DEFAULT_ALPHA_R = 100.0
"""Default ``alpha_r`` [1/s]: time constant 10 ms, 1 % of a gap left after 46 ms (0.18 of a 0.25 s phase)."""

DEFAULT_ALPHA_T = 100.0
"""Default ``alpha_t`` [1/s]: sliding along the boundary at ``alpha_r + alpha_t`` in the null space."""

DEFAULT_ALPHA_N = 200.0
"""Default ``alpha_n`` [1/s]: twice ``alpha_r`` so one step back undoes more than one step out."""

STATUS_OK = 0
STATUS_RECOVERED = 1
STATUS_MODEL_INFEASIBLE = 2
STATUS_SINGULAR_SUPPORT = 3
STATUS_INVALID_INPUT = 4
STATUS_NON_FINITE_INPUT = 5
STATUS_NON_FINITE_RESULT = 6
STATUS_INFEASIBLE_ROWS = 7
STATUS_NAMES = ("ok", "recovered", "model_infeasible", "singular_support",
                "invalid_input; fallback: last command", "non_finite_input; fallback: last command",
                "non_finite_result; fallback: last command", "infeasible_rows; fallback: last command")
"""Status strings of the ``Command``, indexed by the status codes above. Codes
>= :data:`FALLBACK_FROM` are fallbacks (``Command.fallback`` is True): a singular support
holds ``x_w`` and applies ``K (x_w - x_p)``; an invalid or non-finite observation (checked on every
call, :mod:`governors.validate`) or a non-finite result holds ``x_w`` and repeats the last good
``a`` (zero before the first good step). The invalid/non-finite statuses name the field. ``infeasible_rows``: the
force bound excludes the unilateral row at a stance foot (:func:`governors.tip.bound_conflict`): ``x_w`` held,
the last good ``a``."""

FALLBACK_FROM = STATUS_SINGULAR_SUPPORT
"""The first status code that is a fallback."""

INVALID_FROM = STATUS_INVALID_INPUT
"""The first status code of a bad observation or result (its status string names the field)."""


# ---------------------------------------------------------------------------------------- buffer layout
WORK_WIDTH = 6
"""Columns of the kernel's ``work`` array (the reference's dimension)."""

ERG_WORK = Layout([
    ("gains", 1),    # alpha_r, alpha_t, alpha_n [1/s], recover flag (0/1)
    ("x_w", 1),      # the applied reference, kept across steps [m, m/s]
    ("J_r", MAX_ROWS),  # constraint rows on the reference (the first 2 (F + 1) used: 10 for four faces)
    ("J_a", MAX_ROWS),  # constraint rows on the acceleration (columns 0-2)
    ("M", 6),        # TIP force split (columns 0-2)
    ("Q", 6),        # Gram-Schmidt basis
    ("v", 1),        # rate of x_w; the recovery's step
    ("x_c", 1),      # the recovery's interior point
    ("x_next", 1),   # the updated x_w before it is accepted
    ("R", 6),        # triangular factor of the recovery's min-norm step
    ("targets", 1),  # its targets
    ("y", 1),        # its solution
    ("last_a", 1),   # the last good a (columns 0-2): the fallback of an invalid call [m/s^2]
    ("frame", 3),    # the surface frame the pyramids are aligned with (columns 0-2; rows t_1, t_2, n): identity level
])
"""The rows of the kernel's ``work`` array (float64, ``WORK_WIDTH`` wide, kept by the enforcer), in order: a
:class:`plant.layout.Layout` whose unit is a row (``ERG_WORK.offset("J_r")`` is the first row of ``J_r``)."""

WORK_SHAPE = (ERG_WORK.size, WORK_WIDTH)
"""Shape of ``work``."""

ERG_OUT = Layout([
    ("a", 3),        # commanded acceleration [m/s^2]
    ("x_w", 6),      # applied reference [m, m/s]
    ("grf", 6),      # TIP GRF at x_w, (2, 3) row-major [N]
    ("h_r", MAX_ROWS),     # constraint values at the target [N] (the first 2 (F + 1) used)
    ("h_w", MAX_ROWS),     # constraint values at the applied reference [N]
    ("d_r", MAX_ROWS),     # scratch: row offsets
    ("d_a", MAX_ROWS),     # scratch: acceleration-row offsets
    ("h", MAX_ROWS),       # scratch: constraint values of the recovery
    ("active", MAX_ROWS),  # scratch: the recovery's active-row flags
    ("recover_passes", 1),  # min-norm passes the recovery used (0: none; RECOVER_PASSES + 1: it took the ray step)
])
"""The entries of the kernel's ``out`` array (float64, fresh every call), in order; the first five are the
enforcer's outputs, then the kernel's scratch, then the count of recovery passes (for the worst-case report,
bench/timing/kernel_layers.py)."""

OUT_SIZE = ERG_OUT.size
"""Length of ``out``."""

RESULT_SIZE = ERG_OUT.end("h_w")
"""Length of the outputs at the head of ``out`` (``a``, ``x_w``, ``grf``, ``h_r``, ``h_w``)."""
