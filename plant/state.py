"""Layout of the HROM state vector: the paper's 42 entries, then the contact state (12).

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

RIGID_STATE_SIZE = 42
"""Entries of the paper's state (legs, body attitude, position and velocities)."""
CONTACT_STATE_SIZE = 12
"""Entries of the contact state (anchors and sliding odometers)."""
STATE_SIZE = RIGID_STATE_SIZE + CONTACT_STATE_SIZE
INPUT_SIZE = 12
N_LEGS = 4
LEG_NAMES = ("FR", "FL", "HR", "HL")
TROT_PAIRS = ((0, 3), (1, 2))  # (FR, HL) and (FL, HR)

PHI = slice(0, 4)
GAMMA = slice(4, 8)
LENGTH = slice(8, 12)
Q_LEGS = slice(0, 12)
PHI_RATE = slice(12, 16)
GAMMA_RATE = slice(16, 20)
LENGTH_RATE = slice(20, 24)
QD_LEGS = slice(12, 24)
ROTATION = slice(24, 33)
POSITION = slice(33, 36)
VELOCITY = slice(36, 39)
OMEGA = slice(39, 42)
RIGID = slice(0, 42)
ANCHORS = slice(42, 50)
SLID = slice(50, 54)
CONTACT = slice(42, 54)

# Integer offsets (for compiled code, which cannot take slices as constants).
I_PHI, I_GAMMA, I_LENGTH = 0, 4, 8
I_QD = 12
I_ROT, I_POS, I_VEL, I_OMEGA = 24, 33, 36, 39
I_ANCHOR, I_SLID = 42, 50
