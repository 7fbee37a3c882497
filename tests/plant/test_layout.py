"""plant/layout.py: offsets derived from one declaration (the closed loop's buffers:
tests/bench/loop/test_buffers.py)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.analysis import schema
from plant import params_fast
from plant.exceptions import InputError, ShapeError
from plant.layout import Layout


def test_offsets_follow_the_sizes_in_order():
    layout = Layout([("a", 1), ("b", 3), ("c", 2)])
    assert layout.names == ("a", "b", "c")
    assert [layout.offset(n) for n in layout.names] == [0, 1, 4]
    assert layout.size == 6 and layout.end("b") == 4 and layout.slice("c") == slice(4, 6)
    packed = layout.pack({"b": [1.0, 2.0, 3.0], "c": np.array([[4.0, 5.0]])})
    assert packed.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


@pytest.mark.parametrize("fields", [[("a", 1), ("a", 2)], [("a", 0)], [("a", 1.5)], [("a", True)]])
def test_bad_declarations_are_refused(fields):
    with pytest.raises(InputError, match="Layout field"):
        Layout(fields)


def test_pack_refuses_unknown_fields_and_wrong_sizes():
    layout = Layout([("a", 2)])
    with pytest.raises(InputError, match="one of: a"):
        layout.pack({"b": 1.0})
    with pytest.raises(ShapeError, match="'a'"):
        layout.pack({"a": [1.0, 2.0, 3.0]})


def test_schema_groups_cover_every_column_once():
    names = [n for group in schema.GROUPS.values() for n in group]
    assert sorted(names) == sorted(schema.COLUMN_NAMES) and len(names) == len(set(names))
    assert schema.group_columns("p") == ("p_x", "p_y", "p_z") and schema.group_size("grf") == 12
    with pytest.raises(InputError, match="log column group"):
        schema.group_columns("nope")


# ---------------------------------------------------------------- the declarations of plant/ and governors/
def test_span_dtype_fields_and_repr():
    layout = Layout([("a", 2), ("b", 3), ("c", 1)], dtype=np.int64)
    assert layout.span("a", "b") == slice(0, 5) and layout.span("b", "b") == layout.slice("b")
    assert layout.fields == (("a", 0, 2), ("b", 2, 3), ("c", 5, 1))
    packed = layout.pack({"c": 7, "a": [1, 2]})
    assert packed.dtype == np.int64 and packed.tolist() == [1, 2, 0, 0, 0, 7]
    assert repr(layout) == "Layout([('a', 2), ('b', 3), ('c', 1)], dtype=int64)"
    with pytest.raises(InputError, match="declared after 'b'"):
        layout.span("b", "a")


def _declared_layouts() -> dict:
    """Every flat buffer of plant/ and governors/ declared with a Layout, by a name for the messages."""
    from governors import active_set, erg_constants
    from governors.qp.backends import gi_numba
    from plant import gait, gait_fast, integrate_fast, state
    from plant.mujoco import convert, model
    from plant.mujoco import fast as mujoco_fast

    return {"state": state.STATE, "body": params_fast.BODY, "ground": params_fast.GROUND, "patch": params_fast.PATCH,
            "rk4 work": integrate_fast.RK4_WORK, "gait params": gait.GAIT_PARAMS, "gait memory": gait.GAIT_MEMORY,
            "speed profile": gait_fast.SPEED_PROFILE, "sensor noise": gait_fast.SENSOR_NOISE,
            "mujoco sensor": model.SENSOR, "qpos": convert.QPOS, "qvel": convert.QVEL,
            "mujoco contact row": mujoco_fast.CONTACT_ROW, "mujoco handles": mujoco_fast.MJ_HANDLES,
            "erg work": erg_constants.ERG_WORK, "erg out": erg_constants.ERG_OUT, "gi out": gi_numba.GI_OUT,
            "active-set rows": active_set._ACTIVE_SET_ROWS}


def test_every_declared_buffer_tiles_its_array():
    """The fields follow one another with no gap or overlap and end at the layout's size."""
    for name, layout in _declared_layouts().items():
        end = 0
        for field, offset, size in layout.fields:
            assert offset == end and size >= 1, (name, field)
            end = offset + size
        assert end == layout.size, name


def test_the_bound_offsets_keep_their_values():
    """Every offset the kernels freeze, bound from a layout, equals the number it had when written by hand (so the
    closed-loop logs stay bit-identical)."""
    from governors import active_set, erg_constants, erg_fast
    from governors.qp.backends import gi_numba
    from plant import gait_fast, ground_fast, integrate_fast
    from plant import state as S
    from plant.mujoco import convert, model
    from plant.mujoco import fast as mf

    assert (S.I_PHI, S.I_GAMMA, S.I_LENGTH, S.I_QD, S.I_ROT, S.I_POS, S.I_VEL, S.I_OMEGA, S.I_ANCHOR, S.I_SLID) == (
        0, 4, 8, 12, 24, 33, 36, 39, 42, 50)
    assert (S.I_PHI_RATE, S.I_GAMMA_RATE, S.I_LENGTH_RATE) == (12, 16, 20)
    assert (S.RIGID_STATE_SIZE, S.CONTACT_STATE_SIZE, S.STATE_SIZE) == (42, 12, 54)
    assert (S.Q_LEGS, S.QD_LEGS, S.ROTATION, S.RIGID, S.CONTACT) == (
        slice(0, 12), slice(12, 24), slice(24, 33), slice(0, 42), slice(42, 54))
    pp = params_fast
    assert (pp.B_MASS, pp.B_INERTIA, pp.B_HIPS, pp.B_FORCE, pp.BODY_SIZE) == (0, 1, 4, 16, 37)
    # the actuator limits, appended after F_ext (docs/plant.md 2d)
    assert (pp.B_ACT, pp.B_ACT_ON, pp.B_FORCE_MAX, pp.B_Q_MIN, pp.B_Q_MAX, pp.B_RATE_MAX, pp.B_ACCEL_MAX,
            pp.B_LIMITS) == (19, 19, 20, 21, 24, 27, 30, 33)
    assert [pp.G_K_GZ, pp.G_K_DZ, pp.G_MU_S, pp.G_MU_C, pp.G_MU_V, pp.G_V_S, pp.G_V_EPS, pp.G_K_T, pp.G_D_T,
            pp.G_MODEL, pp.G_SIN, pp.G_COS, pp.G_N_PATCHES, pp.G_PATCHES] == list(range(14))
    assert (pp.PATCH_X_MIN, pp.PATCH_X_MAX, pp.PATCH_MU_S, pp.PATCH_MU_C, pp.PATCH_SIZE, pp.GROUND_SIZE) == (
        0, 1, 2, 3, 4, 45)
    assert (integrate_fast.W_K1, integrate_fast.W_K2, integrate_fast.W_K3, integrate_fast.W_K4,
            integrate_fast.W_STAGE_STATE, integrate_fast.W_FEET, integrate_fast.WORK_ROWS) == (0, 1, 2, 3, 4, 5, 7)
    assert ground_fast.CONTACT_SLID == 8
    gf = gait_fast
    assert [gf.P_JOINT_KP, gf.P_JOINT_KD, gf.P_STEP_TIME, gf.P_SWING_APEX, gf.P_SWING_OFFSET_X, gf.P_TD_DEPTH,
            gf.P_CAPTURE_GAIN, gf.P_NEUTRAL_POINT, gf.P_PLACE_VEL_FB, gf.P_ATT_ON, gf.P_ATT_KP, gf.P_ATT_KD,
            gf.P_HEIGHT_DAMP, gf.P_TD_VEL_FIX, gf.P_HEAD_PLACE, gf.P_HEAD_GAIN, gf.P_ATT_HEAD, gf.P_SLOPE_TAN,
            gf.P_SLOPE_SEC, gf.P_STEERING, gf.N_PRM] == list(range(21))
    assert (gf.C_D, gf.C_DD, gf.C_SW0, gf.C_TH, gf.C_THD, gf.C_STANCE, gf.C_T0, gf.C_T1, gf.C_VREF, gf.C_SWT,
            gf.C_HEADING, gf.C_YAW_RATE, gf.N_CS) == (0, 12, 24, 36, 39, 42, 46, 47, 48, 51, 63, 64, 65)
    assert (gf.SP_COUNT, gf.SP_BREAKPOINTS, gf.SPEED_PROFILE_SIZE) == (0, 1, 67)
    assert (gf.N_POS, gf.N_VEL, gf.N_ATT, gf.N_OMEGA, gf.SENSOR_NOISE.size) == (0, 3, 6, 9, 12)
    assert (model.S_FOUND, model.S_FORCE, model.S_DIST, model.S_POS, model.S_NORMAL, model.S_TANGENT,
            model.S_LINVEL, model.SENSOR_SIZE) == (0, 1, 4, 5, 8, 11, 14, 17)
    assert model.SENSOR_FIELDS == ("found", "force", "dist", "pos", "normal", "tangent", "linvel")
    assert (convert.NQ, convert.NV, convert.NU, convert.Q_POS, convert.Q_QUAT, convert.Q_LEGS0, convert.V_VEL,
            convert.V_OMEGA, convert.V_LEGS0) == (19, 18, 12, 0, 3, 7, 0, 3, 6)
    assert (mf.C_FORCE, mf.C_SLIP, mf.C_POINT, mf.C_DEPTH, mf.C_FOUND, mf.N_CONTACT) == (0, 3, 6, 9, 10, 11)
    assert (mf.MJ_STEP, mf.MJ_MODEL, mf.MJ_DATA, mf.MJ_HANDLES.dtype) == (0, 1, 2, np.dtype(np.int64))
    work = erg_constants.ERG_WORK
    assert [work.offset(n) for n in work.names] == [0, 1, 2, 50, 98, 104, 110, 111, 112, 113, 119, 120, 121, 122]
    assert erg_constants.WORK_SHAPE == erg_fast.WORK_SHAPE == (125, 6)
    out = erg_constants.ERG_OUT
    assert [out.offset(n) for n in out.names] == [0, 3, 9, 15, 63, 111, 159, 207, 255, 303]
    assert (erg_constants.OUT_SIZE, erg_constants.RESULT_SIZE) == (304, 111)
    assert (gi_numba.OUT_U, gi_numba.OUT_F, gi_numba.OUT_ITER, gi_numba.OUT_A, gi_numba.OUT_SIZE) == (0, 6, 9, 10, 13)
    assert (active_set._ACT, active_set._ACT_K, active_set._ACT_R, active_set._IN) == (0, 1, 2, 3)


def test_the_packers_fill_the_declared_fields():
    """pack_params, GaitParams.pack and pack_speed_profile write each value into its named field."""
    from plant import gait, gait_fast
    from plant.params import GroundParams, HuskyParams

    husky = HuskyParams()
    ground = GroundParams(slope_deg=5.0, patches=[{"x_min_m": 0.5, "x_max_m": 1.0, "mu_s": 0.1}])
    body, gnd = params_fast.pack_params(husky, ground)
    assert body[params_fast.B_MASS] == husky.mass
    np.testing.assert_array_equal(body[params_fast.BODY.slice("hip_offsets_m")], np.ravel(husky.hip_offsets))
    assert gnd[params_fast.G_N_PATCHES] == 1 and gnd[params_fast.G_MODEL] == params_fast.MODEL_STICK_SLIP
    assert gnd[params_fast.G_PATCHES + params_fast.PATCH_MU_C] == ground.patches[0].mu_c
    assert params_fast.friction_at(0.7, gnd) == (0.1, ground.patches[0].mu_c) and params_fast.patch_at(0.2, gnd) == -1
    prm = gait.GaitParams(capture_gain_s=0.05, neutral_point=False).pack(5.0)
    assert prm[gait_fast.P_CAPTURE_GAIN] == 0.05 and prm[gait_fast.P_NEUTRAL_POINT] == 0.0
    assert prm[gait_fast.P_SLOPE_TAN] == np.tan(np.radians(5.0))
    profile = gait_fast.pack_speed_profile(np.array([[0.5, 0.2], [2.0, 0.2], [2.5, 0.4]]))
    assert profile[gait_fast.SP_COUNT] == 3 and profile[gait_fast.SP_BREAKPOINTS + 5] == 0.4
    assert gait_fast.distance_along(profile, 3.0)[1] == 0.4
