"""The per-control-step log schema (docs/harness.md), declared in one place.

Every column of :attr:`bench.harness.Result.log` is listed here with its dtype,
unit and meaning. :func:`check_log` verifies a DataFrame (e.g. one read back
from a parquet file) against it and raises :class:`LogSchemaError` naming the
first offending column.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.exceptions import GrfbenchError
from plant.state import LEG_NAMES


class LogSchemaError(GrfbenchError, ValueError):
    """A log does not match the declared schema."""


@dataclass(frozen=True)
class Column:
    """One log column: name, pandas dtype, unit and meaning."""

    name: str
    dtype: str
    unit: str
    description: str


def _vec(prefix: str, axes: str, dtype: str, unit: str, what: str) -> list[Column]:
    return [Column(f"{prefix}{ax}", dtype, unit, f"{what}, {ax} component") for ax in axes]


_REF = ("px", "py", "pz", "vx", "vy", "vz")

LOG_COLUMNS: tuple[Column, ...] = tuple(
    [
        Column("time_s", "float64", "s", "simulation time at the start of the control step"),
        Column("stance_pair", "int8", "-", "0: (FR, HL) in stance, 1: (FL, HR), -1: all four feet (standing phase)"),
        *_vec("p_", "xyz", "float64", "m", "body CoM position, world"),
        *_vec("v_", "xyz", "float64", "m/s", "body CoM velocity, world"),
        Column("roll_rad", "float64", "rad", "body roll (ZYX Euler angles of R_B)"),
        Column("pitch_rad", "float64", "rad", "body pitch"),
        Column("yaw_rad", "float64", "rad", "body yaw"),
        *_vec("w_", "xyz", "float64", "rad/s", "body angular velocity, body frame"),
        *[Column(f"xr_{c}", "float64", "m or m/s", f"target reference x_r, {c}") for c in _REF],
        *[Column(f"xw_{c}", "float64", "m or m/s", f"applied reference x_w, {c} (NaN if the enforcer has none)") for c in _REF],
        *_vec("a_", "xyz", "float64", "m/s^2", "commanded body acceleration"),
        *[
            Column(f"grf_{leg}_{ax}", "float64", "N", f"actual plant GRF of foot {leg}, {ax}")
            for leg in LEG_NAMES
            for ax in "xyz"
        ],
        *[Column(f"grf_pred_{i}_{ax}", "float64", "N", f"enforcer's predicted GRF of stance foot {i}, {ax} (NaN if none)") for i in (1, 2) for ax in "xyz"],
        *[Column(f"h_r_{k}", "float64", "N", f"TIP model constraint row {k} at the target reference") for k in range(10)],
        *[Column(f"h_w_{k}", "float64", "N", f"TIP model constraint row {k} at the applied command") for k in range(10)],
        Column("h_r_min", "float64", "N", "min over rows of h_r (< 0: the target would violate the model constraint)"),
        Column("h_w_min", "float64", "N", "min over rows of h_w (< 0: the applied command violates the model constraint)"),
        *[Column(f"friction_ratio_{i}", "float64", "-", f"actual max(|u_x|,|u_y|)/u_z of stance foot {i} (NaN if u_z <= 0)") for i in (1, 2)],
        *[Column(f"violation_{i}_N", "float64", "N", f"actual max(0, max(|u_x|,|u_y|) - mu_s u_z, u_min - u_z) of stance foot {i}") for i in (1, 2)],
        *[Column(f"slip_{i}_mps", "float64", "m/s", f"horizontal speed of stance foot {i}") for i in (1, 2)],
        *[Column(f"sliding_{i}", "bool", "-", f"stance foot {i} is at its friction limit on an axis (slides; plant.ground)") for i in (1, 2)],
        *[Column(f"sliding_speed_{i}_mps", "float64", "m/s", f"horizontal speed of stance foot {i} while it slides, else 0") for i in (1, 2)],
        *[Column(f"slid_{leg}_m", "float64", "m", f"plant odometer of foot {leg}: distance its anchor was dragged in contact since t = 0") for leg in LEG_NAMES],
        Column("compute_ns", "int64", "ns", "perf_counter_ns around the enforcer call only"),
        Column("solver_status", "string", "-", "enforcer/solver status ('ok' when nothing to report)"),
        Column("solver_iterations", "int32", "-", "solver iterations (0 where not applicable)"),
        Column("solver_time_us", "float64", "us", "time inside the solver as the solver reports it (NaN if not reported)"),
        Column("fallback", "bool", "-", "the command is a fallback after a solver failure"),
    ]
)

COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in LOG_COLUMNS)
DTYPES: dict[str, str] = {c.name: c.dtype for c in LOG_COLUMNS}


def check_log(df) -> None:
    """Raise :class:`LogSchemaError` unless ``df`` has exactly the declared columns, in order, with their dtypes."""
    names = tuple(df.columns)
    if names != COLUMN_NAMES:
        missing = [n for n in COLUMN_NAMES if n not in names]
        extra = [n for n in names if n not in COLUMN_NAMES]
        raise LogSchemaError(
            f"log columns do not match the schema: missing {missing or 'none'}, unexpected {extra or 'none'}"
            + ("" if missing or extra else " (order differs)")
        )
    for col in LOG_COLUMNS:
        actual = str(df[col.name].dtype)
        if actual != col.dtype:
            raise LogSchemaError(f"log column {col.name!r} has dtype {actual}, schema says {col.dtype}")
