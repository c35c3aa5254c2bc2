"""ECM kinematics and endoscope projection as plain array maths.

All functions take arrays with a leading batch axis and never touch a simulator.
Conventions
-----------
* World frame: z up, the table top at z = 0.
* Joints q = (yaw, pitch, insertion, roll) as in SurRoL's ECM (rad, rad, m, rad).
* Camera axes (right, up, back) form a right-handed basis and are stored as the columns
  of a rotation matrix; the optical axis (forward) is -back.
* Normalised image coordinates are ±1 at the image border: u right, v down.
"""

from __future__ import annotations

import numpy as np

# Remote centre of motion (RCM) in the world, and the RCM frame's axes (columns), from SurRoL.
RCM_POSITION = np.array([0.5313, 0.0, 0.7841])
_S30, _C30 = 0.5, float(np.sqrt(3.0) / 2.0)
WORLD_R_RCM = np.array([[0.0, _C30, _S30], [-1.0, 0.0, 0.0], [0.0, -_S30, _C30]])
EYE_OFFSET = 0.0007  # eye = (insertion + offset) * forward, measured on SurRoL's ECM
FOV_Y = float(np.deg2rad(60.0))
TAN_HALF_FOV = float(np.tan(FOV_Y / 2.0))
START_JOINTS = np.array([0.0, 0.0, 0.02, 0.0])
JOINT_LOW = np.array([-np.pi / 2, -np.deg2rad(45.0), -0.01, -np.pi])
JOINT_HIGH = np.array([np.pi / 2, np.deg2rad(66.4), 0.254, np.pi])
_UP_WORLD_IN_RCM = WORLD_R_RCM[2]  # world z axis expressed in the RCM frame


def pointing_basis(yaw: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, ...]:
    """RCM-frame right and up axes at roll 0, as components (r0x, r0z, u0x, u0y, u0z).

    The optical axis is (sin y cos p, -sin p, -cos y cos p), as on SurRoL's ECM; right is
    (-cos y, 0, -sin y) and up is (-sin y sin p, -cos p, cos y sin p).
    """
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return -cy, -sy, -sy * sp, -cp, cy * sp, cp, sy, sp


def rcm_rotation(joints: np.ndarray) -> np.ndarray:
    """Camera axes in the RCM frame, [B, 3, 3] with columns (right, up, back)."""
    r0x, r0z, u0x, u0y, u0z, cp, sy, sp = pointing_basis(joints[:, 0], joints[:, 1])
    c, s = np.cos(joints[:, 3]), np.sin(joints[:, 3])
    m = np.empty((len(joints), 3, 3))
    m[:, 0, 0] = c * r0x + s * u0x
    m[:, 1, 0] = s * u0y
    m[:, 2, 0] = c * r0z + s * u0z
    m[:, 0, 1] = c * u0x - s * r0x
    m[:, 1, 1] = c * u0y
    m[:, 2, 1] = c * u0z - s * r0z
    m[:, 0, 2] = -sy * cp
    m[:, 1, 2] = sp
    m[:, 2, 2] = -r0x * cp
    return m


def camera_rotation(joints: np.ndarray) -> np.ndarray:
    """World rotation [B, 3, 3] whose columns are the camera's right, up and back axes."""
    return WORLD_R_RCM @ rcm_rotation(joints)


def eye_position(joints: np.ndarray, back: np.ndarray) -> np.ndarray:
    """World position [B, 3] of the camera eye, given the world back axis [B, 3]."""
    return RCM_POSITION - (joints[:, 2:3] + EYE_OFFSET) * back


def level_roll(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Roll that keeps the image horizon level: right axis horizontal, up axis upwards.

    right(roll) = cos(roll) right0 + sin(roll) up0, so its world z vanishes at
    roll = atan2(-right0_z, up0_z), where up0_z > 0.
    """
    r0x, r0z, u0x, u0y, u0z, *_ = pointing_basis(yaw, pitch)
    w = _UP_WORLD_IN_RCM
    return np.arctan2(-(w[0] * r0x + w[2] * r0z), w[0] * u0x + w[1] * u0y + w[2] * u0z)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def misorientation(joints: np.ndarray) -> np.ndarray:
    """Signed roll error θ* (rad) about the optical axis relative to a level horizon."""
    return wrap_angle(joints[:, 3] - level_roll(joints[:, 0], joints[:, 1]))


def project(
    points: np.ndarray, eye: np.ndarray, rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates [B, 2] (u right, v down) and depth [B] of points [B, 3].

    Points behind the camera are reported at ±10, far outside the image.
    """
    local = ((points - eye)[:, :, None] * rotation).sum(1)  # (right, up, back) components
    depth = -local[:, 2]
    scale = 1.0 / (np.maximum(depth, 1e-6) * TAN_HALF_FOV)
    uv = local[:, :2] * np.array([1.0, -1.0]) * scale[:, None]
    uv = np.where(depth[:, None] > 1e-6, uv, np.where(uv >= 0, 10.0, -10.0))
    return np.minimum(np.maximum(uv, -10.0), 10.0), depth


def aim_point(eye: np.ndarray, back: np.ndarray, plane_z: float) -> np.ndarray:
    """Where the optical axis meets the plane z = plane_z, [B, 3]; nan if it points away."""
    forward = -back
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane_z - eye[:, 2]) / forward[:, 2]
    t = np.where(t > 0, t, np.nan)
    return eye + t[:, None] * forward


def local_turn(pan: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """Rotation [B, 3, 3] in camera coordinates: turn about up by `pan`, then right by `tilt`.

    Right-multiplying a camera rotation by it turns the camera about its own axes.
    """
    ca, sa, cb, sb = np.cos(pan), np.sin(pan), np.cos(tilt), np.sin(tilt)
    m = np.empty((len(pan), 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = ca, sa * sb, sa * cb
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = 0.0, cb, -sb
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = -sa, ca * sb, ca * cb
    return m


def joints_after_turn(
    joints: np.ndarray,
    pan: np.ndarray,
    tilt: np.ndarray,
    roll_gain: float,
    rcm_axes: np.ndarray | None = None,
) -> np.ndarray:
    """Joint values after turning the camera about the RCM, then correcting the roll.

    The new yaw and pitch point the optical axis where the turn took it; the roll is the
    one that keeps the turned right axis, after which the automatic controller removes
    `roll_gain` times the roll error relative to a level horizon. `rcm_axes` may pass
    `rcm_rotation(joints)` when the caller has it already.
    """
    if rcm_axes is None:
        rcm_axes = rcm_rotation(joints)
    turned = rcm_axes @ local_turn(pan, tilt)
    forward = -turned[:, :, 2]
    pitch = -np.arcsin(np.minimum(np.maximum(forward[:, 1], -1.0), 1.0))
    yaw = np.arctan2(forward[:, 0], -forward[:, 2])
    yaw = np.minimum(np.maximum(yaw, JOINT_LOW[0]), JOINT_HIGH[0])
    pitch = np.minimum(np.maximum(pitch, JOINT_LOW[1]), JOINT_HIGH[1])
    r0x, r0z, u0x, u0y, u0z, *_ = pointing_basis(yaw, pitch)
    right = turned[:, :, 0]
    roll = np.arctan2(
        right[:, 0] * u0x + right[:, 1] * u0y + right[:, 2] * u0z,
        right[:, 0] * r0x + right[:, 2] * r0z,
    )
    w = _UP_WORLD_IN_RCM
    level = np.arctan2(-(w[0] * r0x + w[2] * r0z), w[0] * u0x + w[1] * u0y + w[2] * u0z)
    roll = wrap_angle(roll + roll_gain * wrap_angle(level - roll))
    out = joints.copy()
    out[:, 0], out[:, 1], out[:, 3] = yaw, pitch, roll
    return out


def joints_looking_at(points: np.ndarray, insertion: float = START_JOINTS[2]) -> np.ndarray:
    """Joints [B, 4] whose optical axis passes through world points [B, 3], horizon level.

    The eye lies on the ray from the RCM along the optical axis, so pointing that axis from
    the RCM towards a point makes the point project exactly onto the image centre.
    """
    direction = points - RCM_POSITION
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    local = direction @ WORLD_R_RCM
    pitch = -np.arcsin(np.clip(local[:, 1], -1.0, 1.0))
    yaw = np.arctan2(local[:, 0], -local[:, 2])
    joints = np.stack([yaw, pitch, np.full_like(yaw, insertion), np.zeros_like(yaw)], 1)
    joints[:, 3] = level_roll(yaw, pitch)
    return joints


# --- SurRoL's own quantities (observation="surrol", reward="surrol") ----------------------
def surrol_tip_rotation(rotation: np.ndarray) -> np.ndarray:
    """SurRoL's tool-tip frame [B, 3, 3] (columns: image left, image up, forward) from a
    camera rotation with columns (right, up, back), in whatever frame that one is given."""
    return np.stack([-rotation[:, :, 0], rotation[:, :, 1], -rotation[:, :, 2]], -1)


_TIP0 = surrol_tip_rotation(camera_rotation(np.zeros((1, 4))))[0]  # all joints at 0


def surrol_dz(rotation: np.ndarray) -> np.ndarray:
    """SurRoL's misorientation dz [B] (rad): the rotation about world z of the tip frame's
    first two axes relative to the all-zero-joint camera, arctan(x / y) as SurRoL takes it."""
    r1, r2 = _TIP0, surrol_tip_rotation(rotation)
    x = (r1[0, 0] * r2[:, 1, 0] - r1[1, 0] * r2[:, 0, 0]
         + r1[0, 1] * r2[:, 1, 1] - r1[1, 1] * r2[:, 0, 1])
    y = (r1[0, 0] * r2[:, 1, 1] - r1[1, 0] * r2[:, 0, 1]
         - r1[0, 1] * r2[:, 1, 0] + r1[1, 1] * r2[:, 0, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        dz = np.arctan(x / y)
    return np.nan_to_num(dz)


def surrol_tip_pose(joints: np.ndarray, rcm_axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip position [B, 3] and x-y-z Euler angles [B, 3] in the RCM frame, as SurRoL's
    observation holds them; `rcm_axes` = rcm_rotation(joints)."""
    position = -(joints[:, 2:3] + EYE_OFFSET) * rcm_axes[:, :, 2]
    r = surrol_tip_rotation(rcm_axes)
    roll = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    pitch = np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return position, np.stack([roll, pitch, yaw], -1)
