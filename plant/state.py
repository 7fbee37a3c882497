"""Layout of the HROM state vector: the paper's 42 entries, then the contact state (12).

Declared once, as :data:`STATE` (a :class:`plant.layout.Layout`); every slice and integer offset below is bound
from it.

``x = [phi(4), gamma(4), r(4), phid(4), gammad(4), rd(4), R_B row-major(9), p_B(3), v_B(3), w_B(3),
anchors(4 x 2), slid(4)]``

* ``phi``   hip frontal angle of each leg, rotation about body x [rad]
* ``gamma`` hip sagittal angle of each leg, rotation about body y [rad]
* ``r``     leg (prismatic) length [m]
* ``*d``    their rates [rad/s, m/s]
* ``R_B``   body-to-world rotation matrix, stored row-major [-]
* ``p_B``   body centre of mass position, world frame [m]
* ``v_B``   body centre of mass velocity, world frame [m/s]
* ``w_B``   body angular velocity, **body** frame [rad/s]

* ``anchors`` stick-slip anchor point of each foot on the ground, world ``(x, y)`` per leg [m]
  (``anchors[2 i : 2 i + 2]`` for leg ``i``; docs/plant.md section 2b)
* ``slid``  distance each foot's anchor has been dragged while the foot touched the ground,
  accumulated since the start [m] (the plant's sliding odometer)

The first 42 entries are the paper's state (section III-A, in the paper's order); the last 12 are
the contact state the stick-slip friction law needs, carried in the state so that a run restarts
exactly from a saved state. Their time derivative is zero: they change only in the once-per-step
contact update (:func:`plant.ground.update_contact_state`). Under the ``"regularised"`` friction law
the anchors follow the feet and ``slid`` accumulates the feet's horizontal path while in contact.

Legs are ordered FR, FL, HR, HL (indices 0..3). The leg input ``u_L`` (12,) is
the joint acceleration ``[phidd(4), gammadd(4), rdd(4)]`` [rad/s^2, m/s^2].
"""

from __future__ import annotations

from plant.layout import Layout

STATE = Layout([
    ("phi", 4), ("gamma", 4), ("length", 4),                # hip frontal, hip sagittal angles [rad], leg lengths [m]
    ("phi_rate", 4), ("gamma_rate", 4), ("length_rate", 4),  # their rates [rad/s, m/s]
    ("rotation", 9),                                         # R_B row-major [-]
    ("position", 3), ("velocity", 3),                        # p_B [m], v_B [m/s], world frame
    ("omega", 3),                                            # w_B, body frame [rad/s]
    ("anchors", 8),                                          # stick-slip anchor (x, y) per foot, world [m]
    ("slid", 4),                                             # sliding odometer per foot [m]
])
"""The state vector ``x``, declared once: every slice and offset below is bound from it."""

RIGID = STATE.span("phi", "omega")
CONTACT = STATE.span("anchors", "slid")
RIGID_STATE_SIZE = RIGID.stop
"""Entries of the paper's state (legs, body attitude, position and velocities)."""
CONTACT_STATE_SIZE = CONTACT.stop - CONTACT.start
"""Entries of the contact state (anchors and sliding odometers)."""
STATE_SIZE = STATE.size
INPUT_SIZE = 12
N_LEGS = 4
LEG_NAMES = ("FR", "FL", "HR", "HL")
TROT_PAIRS = ((0, 3), (1, 2))  # (FR, HL) and (FL, HR)

PHI = STATE.slice("phi")
GAMMA = STATE.slice("gamma")
LENGTH = STATE.slice("length")
Q_LEGS = STATE.span("phi", "length")
PHI_RATE = STATE.slice("phi_rate")
GAMMA_RATE = STATE.slice("gamma_rate")
LENGTH_RATE = STATE.slice("length_rate")
QD_LEGS = STATE.span("phi_rate", "length_rate")
ROTATION = STATE.slice("rotation")
POSITION = STATE.slice("position")
VELOCITY = STATE.slice("velocity")
OMEGA = STATE.slice("omega")
ANCHORS = STATE.slice("anchors")
SLID = STATE.slice("slid")

# Integer offsets (for compiled code, which cannot take slices as constants).
I_PHI, I_GAMMA, I_LENGTH = STATE.offset("phi"), STATE.offset("gamma"), STATE.offset("length")
I_QD = QD_LEGS.start
"""First joint rate; ``I_QD + I_PHI + leg`` is the rate of ``phi`` of ``leg`` (the rates mirror the joints)."""
I_PHI_RATE, I_GAMMA_RATE, I_LENGTH_RATE = (STATE.offset("phi_rate"), STATE.offset("gamma_rate"),
                                           STATE.offset("length_rate"))
I_ROT, I_POS, I_VEL, I_OMEGA = (STATE.offset("rotation"), STATE.offset("position"), STATE.offset("velocity"),
                                STATE.offset("omega"))
I_ANCHOR, I_SLID = STATE.offset("anchors"), STATE.offset("slid")
