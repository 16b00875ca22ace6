// @ts-check
/**
 * The one place where axes are converted.
 *
 * On the wire (the gateway's topics and services): ROS axes, metres,
 * right-handed: x forward, y left, z up. In the page: three.js and WebXR
 * axes, right-handed: x right, y up, z backwards (a camera looks along -z).
 *
 *     three (x, y, z) = ROS (-y, z, -x)        ROS (x, y, z) = three (-z, -x, y)
 *
 * The map between them is a proper rotation M, so a rotation R becomes
 * M R M^-1: a quaternion's vector part turns like a position and its w stays.
 * A camera's body axes turn with it: the three camera's view direction (-z)
 * becomes ROS x, its up (y) ROS z, which is how a head pose is read in ROS
 * (x forward, z up).
 *
 * Models (GLB) in this workspace are written in ROS axes (z up, origin at the
 * bottom centre), so a model sits under its hologram's object turned by
 * {@link MODEL_BASIS}.
 *
 * Pure functions of plain objects; no three.js import, so they are
 * unit-testable anywhere.
 *
 * @module axes
 */

/** @typedef {{x: number, y: number, z: number}} Vec3 */
/** @typedef {{x: number, y: number, z: number, w: number}} Quat */
/** @typedef {{position: Vec3, orientation: Quat}} PoseMsg  geometry_msgs/Pose */

/**
 * @param {Vec3} p a position in ROS axes
 * @returns {Vec3} the same position in three.js axes
 */
export function rosToThreePosition(p) {
  return { x: -p.y, y: p.z, z: -p.x };
}

/**
 * @param {Vec3} p a position in three.js axes
 * @returns {Vec3} the same position in ROS axes
 */
export function threeToRosPosition(p) {
  return { x: -p.z, y: -p.x, z: p.y };
}

/**
 * @param {Quat} q a rotation in ROS axes
 * @returns {Quat} the same rotation in three.js axes
 */
export function rosToThreeQuaternion(q) {
  return { x: -q.y, y: q.z, z: -q.x, w: q.w };
}

/**
 * @param {Quat} q a rotation in three.js axes
 * @returns {Quat} the same rotation in ROS axes
 */
export function threeToRosQuaternion(q) {
  return { x: -q.z, y: -q.x, z: q.y, w: q.w };
}

/**
 * The rotation M itself as a quaternion (three.js order x, y, z, w): it turns
 * a model written in ROS axes (z up) into three.js axes (y up).
 * @type {Readonly<Quat>}
 */
export const MODEL_BASIS = Object.freeze({ x: -0.5, y: 0.5, z: 0.5, w: 0.5 });

/**
 * A unit quaternion, or the identity for a zero or non-finite one.
 * @param {Quat} q
 * @returns {Quat}
 */
export function normalizeQuaternion(q) {
  const n = Math.hypot(q.x, q.y, q.z, q.w);
  if (!Number.isFinite(n) || n < 1e-9) return { x: 0, y: 0, z: 0, w: 1 };
  return { x: q.x / n, y: q.y / n, z: q.z / n, w: q.w / n };
}

/**
 * A geometry_msgs/Pose (ROS axes) from a pose in three.js axes.
 * @param {Vec3} position
 * @param {Quat} quaternion
 * @returns {PoseMsg}
 */
export function poseMsgFromThree(position, quaternion) {
  return {
    position: threeToRosPosition(position),
    orientation: threeToRosQuaternion(normalizeQuaternion(quaternion)),
  };
}

/**
 * A pose in three.js axes from a geometry_msgs/Pose (ROS axes); missing
 * fields are zero, a missing or zero orientation the identity.
 * @param {Partial<{position: Partial<Vec3>, orientation: Partial<Quat>}>} msg
 * @returns {{position: Vec3, quaternion: Quat}}
 */
export function threePoseFromMsg(msg) {
  const p = msg.position || {};
  const o = msg.orientation || {};
  const pos = { x: Number(p.x) || 0, y: Number(p.y) || 0, z: Number(p.z) || 0 };
  const q = normalizeQuaternion({ x: Number(o.x) || 0, y: Number(o.y) || 0, z: Number(o.z) || 0, w: Number(o.w) || 0 });
  return { position: rosToThreePosition(pos), quaternion: rosToThreeQuaternion(q) };
}

/**
 * A ROS 1 time ({secs, nsecs}: the gateway's default binding) of a time in
 * milliseconds since the epoch.
 * @param {number} ms
 * @returns {{secs: number, nsecs: number}}
 */
export function rosTime(ms) {
  const secs = Math.floor(ms / 1000);
  return { secs, nsecs: Math.min(999999999, Math.round((ms - secs * 1000) * 1e6)) };
}

/**
 * A geometry_msgs/PoseStamped of a pose in three.js axes.
 * @param {Vec3} position
 * @param {Quat} quaternion
 * @param {number} ms the stamp, milliseconds since the epoch
 * @param {string} [frameId] the header's frame_id (the gateway puts the pose in this headset's world whatever it says)
 */
export function poseStampedFromThree(position, quaternion, ms, frameId = "webxr") {
  return { header: { frame_id: frameId, stamp: rosTime(ms) }, pose: poseMsgFromThree(position, quaternion) };
}

/**
 * Transform a point by a column-major 4x4 matrix (three.js / WebXR order).
 * @param {ArrayLike<number>} m 16 numbers, column-major
 * @param {number} x
 * @param {number} y
 * @param {number} z
 * @returns {Vec3}
 */
export function applyMatrix4(m, x, y, z) {
  return {
    x: m[0] * x + m[4] * y + m[8] * z + m[12],
    y: m[1] * x + m[5] * y + m[9] * z + m[13],
    z: m[2] * x + m[6] * y + m[10] * z + m[14],
  };
}
