"""The per-control-step log schema (docs/harness.md), declared in one place.

Every column of :attr:`bench.loop.result.Result.log` is listed here with its dtype,
unit, meaning and group; the harness builds its log, and sizes the buffers it fills, from this list.
:func:`check_log` verifies a DataFrame (e.g. one read back
from a parquet file) against it and raises :class:`LogSchemaError` naming the
first offending column.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.exceptions import GrfbenchError, InputError
from plant.state import LEG_NAMES


class LogSchemaError(GrfbenchError, ValueError):
    """A log does not match the declared schema."""


@dataclass(frozen=True)
class Column:
    """One log column: name, pandas dtype, unit, meaning and the group of columns it belongs to.

    ``group`` names the quantity a set of columns holds together (``"p"``: ``p_x, p_y, p_z``; ``"grf"``:
    the 12 actual GRF components), so that code filling the log can address a whole group by one name
    (:func:`group_columns`) and size its buffers from the schema (:func:`group_size`).
    """

    name: str
    dtype: str
    unit: str
    description: str
    group: str


def _group(group: str, names, dtype: str, unit: str, describe) -> list[Column]:
    """Columns ``names`` of one group; ``describe(name_part)`` gives each one's meaning."""
    return [Column(name, dtype, unit, describe(part), group) for name, part in names]


def _vec(prefix: str, axes: str, dtype: str, unit: str, what: str) -> list[Column]:
    return _group(prefix.rstrip("_"), [(f"{prefix}{ax}", ax) for ax in axes], dtype, unit,
                  lambda ax: f"{what}, {ax} component")


def _per(group: str, name: str, parts, dtype: str, unit: str, what: str) -> list[Column]:
    """One column per ``part`` (stance foot 1/2, a leg, a row; a tuple fills several ``{}``), named
    ``name.format(*part)``."""
    def args(part):
        return part if isinstance(part, tuple) else (part,)

    return _group(group, [(name.format(*args(part)), part) for part in parts], dtype, unit,
                  lambda part: what.format(*args(part)))


_REF = ("px", "py", "pz", "vx", "vy", "vz")
ROW_CLASS_NAMES = ("friction", "unilateral", "force_bound", "workspace")
"""The TIP row classes with a minimum column each (:data:`governors.tip.ROW_CLASSES`, the same names)."""
_STANCE = (1, 2)

LOG_COLUMNS: tuple[Column, ...] = tuple(
    [
        Column("time_s", "float64", "s", "simulation time at the start of the control step", "time"),
        Column("stance_pair", "int8", "-", "0: (FR, HL) in stance, 1: (FL, HR), -1: all four feet (standing phase)",
               "stance_pair"),
        *_vec("p_", "xyz", "float64", "m", "body CoM position, world"),
        *_vec("v_", "xyz", "float64", "m/s", "body CoM velocity, world"),
        Column("roll_rad", "float64", "rad", "body roll (ZYX Euler angles of R_B)", "attitude"),
        Column("pitch_rad", "float64", "rad", "body pitch", "attitude"),
        Column("yaw_rad", "float64", "rad", "body yaw", "attitude"),
        *_vec("w_", "xyz", "float64", "rad/s", "body angular velocity, body frame"),
        *_per("xr", "xr_{}", _REF, "float64", "m or m/s", "target reference x_r, {}"),
        *_per("xw", "xw_{}", _REF, "float64", "m or m/s", "applied reference x_w, {} (NaN if the enforcer has none)"),
        *_vec("a_", "xyz", "float64", "m/s^2", "commanded body acceleration"),
        *_per("grf", "grf_{}_{}", [(leg, ax) for leg in LEG_NAMES for ax in "xyz"], "float64", "N",
              "actual plant GRF of foot {}, {}"),
        *_per("foot", "foot_{}_{}", [(leg, ax) for leg in LEG_NAMES for ax in "xyz"], "float64", "m",
              "position of foot {}, world frame, {}"),
        *_per("grf_pred", "grf_pred_{}_{}", [(i, ax) for i in _STANCE for ax in "xyz"], "float64", "N",
              "enforcer's predicted GRF of stance foot {}, {} (NaN if none)"),
        *_per("h_r", "h_r_{}", range(10), "float64", "N", "TIP model constraint row {} at the target reference"),
        *_per("h_w", "h_w_{}", range(10), "float64", "N", "TIP model constraint row {} at the applied command"),
        Column("h_r_min", "float64", "N", "min over rows of h_r (< 0: the target would violate the model constraint)",
               "h_r_min"),
        Column("h_w_min", "float64", "N",
               "min over rows of h_w (< 0: the applied command violates the model constraint)", "h_w_min"),
        *_per("h_class_min", "h_{}_min_{}", [(at, cls) for at in ("w", "r") for cls in ROW_CLASS_NAMES], "float64",
              "N", "min over the {1} rows of h_{0} ([model] constraints; NaN when the class is off or standing)"),
        *_per("friction_ratio", "friction_ratio_{}", _STANCE, "float64", "-",
              "actual max(|u_1|,|u_2|)/u_n of stance foot {} in the surface frame (world x, y, z on level ground; "
              "NaN if u_n <= 0)"),
        *_per("violation", "violation_{}_N", _STANCE, "float64", "N",
              "actual max(0, max(|u_1|,|u_2|) - mu_s u_n, u_min - u_n) of stance foot {}, with the true mu_s under it"),
        *_per("slip", "slip_{}_mps", _STANCE, "float64", "m/s", "horizontal speed of stance foot {}"),
        *_per("sliding", "sliding_{}", _STANCE, "bool", "-",
              "stance foot {} is at its friction limit on an axis (slides; plant.ground)"),
        *_per("sliding_speed", "sliding_speed_{}_mps", _STANCE, "float64", "m/s",
              "horizontal speed of stance foot {} while it slides, else 0"),
        *_per("slid", "slid_{}_m", LEG_NAMES, "float64", "m",
              "plant odometer of foot {}: distance its anchor was dragged in contact since t = 0"),
        *_per("leg_force", "leg_force_{}_N", LEG_NAMES, "float64", "N",
              "axial compressive force of leg {}: its ground force along the foot-to-hip direction (0 in swing)"),
        *_per("limits", "limits_{}", LEG_NAMES, "int8", "-",
              "actuator limits leg {} met in the control step's physics steps, bits: 1 leg force yield, 2 joint "
              "stop, 4 rate limit, 8 acceleration limit (docs/plant.md 2d; 0 without [actuators])"),
        Column("event", "int16", "-",
               "index (in the scenario's [[events]], time order) of the event in effect: a push while "
               "it acts, a speed change or a payload from its start on (the latest started); -1: none", "event"),
        *_per("push", "push_{}_N", "xyz", "float64", "N",
              "external force the plant applies on the CoM during this control step (a push), world {}"),
        Column("plant_mass_kg", "float64", "kg", "the plant's true body mass (a payload event changes it)",
               "plant_mass"),
        *_per("mu_true", "mu_true_{}", _STANCE, "float64", "-",
              "true static friction coefficient under stance foot {} (its patch's or the ground's; NaN standing)"),
        *_per("patch", "patch_{}", _STANCE, "int8", "-",
              "index of the friction patch under stance foot {} "
              "(ground.patches sorted by x_min_m; -1: none or standing)"),
        Column("mu_model", "float64", "-",
               "friction coefficient the enforcer was given ([model] mu_s, or the smaller true one "
               "under the stance feet with friction = \"under_feet\"); NaN standing", "mu_model"),
        *_per("obs", "obs_{}", _REF, "float64", "m or m/s",
              "observed x_p, {} (the true state plus the [sensing] noise)"),
        Column("compute_ns", "int64", "ns", "perf_counter_ns around the enforcer call only", "compute_ns"),
        Column("solver_status", "string", "-", "enforcer/solver status ('ok' when nothing to report)", "solver_status"),
        Column("solver_iterations", "int32", "-", "solver iterations (0 where not applicable)", "solver_iterations"),
        Column("solver_time_us", "float64", "us",
               "time inside the solver as the solver reports it (NaN if not reported)", "solver_time_us"),
        Column("fallback", "bool", "-", "the command is a fallback after a solver failure", "fallback"),
    ]
)

COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in LOG_COLUMNS)
DTYPES: dict[str, str] = {c.name: c.dtype for c in LOG_COLUMNS}
GROUPS: dict[str, tuple[str, ...]] = {}
"""group -> its column names, in schema order."""
for _column in LOG_COLUMNS:
    GROUPS.setdefault(_column.group, ())
    GROUPS[_column.group] += (_column.name,)
del _column


def group_columns(group: str) -> tuple[str, ...]:
    """The column names of ``group`` (e.g. ``"p"`` -> ``("p_x", "p_y", "p_z")``), in schema order."""
    if group not in GROUPS:
        raise InputError("log column group", group, f"one of: {', '.join(GROUPS)}")
    return GROUPS[group]


def group_size(group: str) -> int:
    """Number of columns of ``group``."""
    return len(group_columns(group))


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
