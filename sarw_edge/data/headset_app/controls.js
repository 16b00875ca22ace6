// @ts-check
/**
 * Desktop controls (walk with WASD or the arrows, look with the mouse under
 * pointer lock or by dragging, click or E to grab and release) and the pure
 * geometry of grabbing and carrying, shared with the WebXR mode.
 *
 * Everything here is in three.js axes (y up, a camera looking along -z) and
 * plain objects: no three.js import.
 *
 * @module controls
 */

/** @typedef {{x: number, y: number, z: number}} Vec3 */
/** @typedef {{x: number, y: number, z: number, w: number}} Quat */

/** The desktop mode's eye height above the floor, metres. */
export const EYE_HEIGHT = 1.6;
/** Walking speed, m/s (a person walking; the simulated human's top speed is 1.36 m/s). */
export const WALK_SPEED = 1.4;
/** A held hologram stays at most this far in front of the eyes, metres. */
export const HOLD_MAX = 0.8;
/** ... and at least this far. */
export const HOLD_MIN = 0.3;
/** The crosshair picks holograms within this angle of the view direction (or of their radius), degrees. */
export const PICK_ANGLE_DEG = 8;

// ------------------------------------------------------------------ quaternions

/**
 * @param {Quat} a
 * @param {Quat} b
 * @returns {Quat} a * b
 */
export function qMul(a, b) {
  return {
    x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
    y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
    z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
    w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
  };
}

/**
 * @param {Quat} q a unit quaternion
 * @returns {Quat} its inverse
 */
export function qInv(q) {
  return { x: -q.x, y: -q.y, z: -q.z, w: q.w };
}

/**
 * @param {Quat} q a unit quaternion
 * @param {Vec3} v
 * @returns {Vec3} v turned by q
 */
export function qRotate(q, v) {
  const r = qMul(qMul(q, { x: v.x, y: v.y, z: v.z, w: 0 }), qInv(q));
  return { x: r.x, y: r.y, z: r.z };
}

/**
 * The rotation about the vertical (three.js y) by `yaw` radians.
 * @param {number} yaw
 * @returns {Quat}
 */
export function qYaw(yaw) {
  return { x: 0, y: Math.sin(yaw / 2), z: 0, w: Math.cos(yaw / 2) };
}

/**
 * A camera's orientation from its yaw (about y, 0: looking along -z) and
 * pitch (about its x, positive: up), radians.
 * @param {number} yaw
 * @param {number} pitch
 * @returns {Quat}
 */
export function qYawPitch(yaw, pitch) {
  return qMul(qYaw(yaw), { x: Math.sin(pitch / 2), y: 0, z: 0, w: Math.cos(pitch / 2) });
}

/**
 * The yaw of a camera orientation: the heading of its view direction (-z) on the floor.
 * @param {Quat} q
 * @returns {number} radians
 */
export function yawOf(q) {
  const f = qRotate(q, { x: 0, y: 0, z: -1 });
  return Math.atan2(-f.x, -f.z);
}

// ------------------------------------------------------------------ reach and picking

/**
 * The distance on the floor (horizontal) between two points: how reach is
 * measured, as for the simulated human, since a person bends to pick up
 * what lies on the floor and the desktop mode's eyes stay at 1.6 m.
 * @param {Vec3} a
 * @param {Vec3} b
 */
export function floorDistance(a, b) {
  return Math.hypot(a.x - b.x, a.z - b.z);
}

/**
 * @typedef {object} Candidate
 * @property {string} id
 * @property {Vec3} center its centre (three.js axes)
 * @property {number} radius its bounding radius, metres
 */

/**
 * The hologram under the crosshair: of those within `reach` (on the floor)
 * of `eye`, the one nearest in angle to the view direction `dir` (a unit
 * vector), within {@link PICK_ANGLE_DEG} or the angle its radius spans.
 * @param {Vec3} eye
 * @param {Vec3} dir
 * @param {Candidate[]} candidates
 * @param {number} reach metres
 * @param {number} [maxAngleDeg]
 * @returns {{id: string, distance: number, angle: number} | null} also the
 *   nearest in angle beyond reach, with `distance` > reach, when none is within it
 */
export function pickTarget(eye, dir, candidates, reach, maxAngleDeg = PICK_ANGLE_DEG) {
  /** @type {{id: string, distance: number, angle: number} | null} */
  let best = null;
  /** @type {{id: string, distance: number, angle: number} | null} */
  let far = null;
  for (const c of candidates) {
    const v = { x: c.center.x - eye.x, y: c.center.y - eye.y, z: c.center.z - eye.z };
    const d = Math.hypot(v.x, v.y, v.z);
    if (d < 1e-6) continue;
    const cos = (v.x * dir.x + v.y * dir.y + v.z * dir.z) / d;
    const angle = Math.acos(Math.max(-1, Math.min(1, cos)));
    const allowed = Math.max((maxAngleDeg * Math.PI) / 180, Math.atan2(c.radius, d));
    if (angle > allowed) continue;
    const hit = { id: c.id, distance: floorDistance(eye, c.center), angle };
    if (hit.distance <= reach) {
      if (!best || angle < best.angle) best = hit;
    } else if (!far || angle < far.angle) {
      far = hit;
    }
  }
  return best || far;
}

// ------------------------------------------------------------------ carrying

/**
 * @typedef {object} CarryOffset
 * @property {Vec3} position the hologram in the camera's frame
 * @property {Quat} rotation the hologram's orientation with the camera's yaw taken out
 */

/**
 * Where a grabbed hologram sits relative to the camera: its position in the
 * camera's frame (its distance kept within [{@link HOLD_MIN}, `holdMax`], so a
 * hologram grabbed from the floor comes up to the hands), and its
 * orientation relative to the camera's heading (it turns with the head
 * about the vertical only, so it stays upright).
 * @param {Vec3} camPos
 * @param {Quat} camQuat
 * @param {Vec3} holoPos
 * @param {Quat} holoQuat
 * @param {number} [holdMax]
 * @returns {CarryOffset}
 */
export function grabOffset(camPos, camQuat, holoPos, holoQuat, holdMax = HOLD_MAX) {
  let p = qRotate(qInv(camQuat), { x: holoPos.x - camPos.x, y: holoPos.y - camPos.y, z: holoPos.z - camPos.z });
  const d = Math.hypot(p.x, p.y, p.z);
  const want = Math.min(holdMax, Math.max(HOLD_MIN, d));
  p = d > 1e-6 ? { x: (p.x * want) / d, y: (p.y * want) / d, z: (p.z * want) / d } : { x: 0, y: 0, z: -want };
  return { position: p, rotation: qMul(qYaw(-yawOf(camQuat)), holoQuat) };
}

/**
 * The pose of a carried hologram for the camera's pose.
 * @param {Vec3} camPos
 * @param {Quat} camQuat
 * @param {CarryOffset} offset
 * @returns {{position: Vec3, quaternion: Quat}}
 */
export function carriedPose(camPos, camQuat, offset) {
  const r = qRotate(camQuat, offset.position);
  return {
    position: { x: camPos.x + r.x, y: camPos.y + r.y, z: camPos.z + r.z },
    quaternion: qMul(qYaw(yawOf(camQuat)), offset.rotation),
  };
}

// ------------------------------------------------------------------ walking

/**
 * One step of walking: `move` (forward, right), each in [-1, 1], for `dt`
 * seconds at `speed` along the heading `yaw`.
 * @param {Vec3} pos
 * @param {number} yaw
 * @param {{forward: number, right: number}} move
 * @param {number} dt
 * @param {number} [speed]
 * @returns {Vec3}
 */
export function walkStep(pos, yaw, move, dt, speed = WALK_SPEED) {
  let f = move.forward;
  let r = move.right;
  const n = Math.hypot(f, r);
  if (n > 1) {
    f /= n;
    r /= n;
  }
  const s = speed * dt;
  // forward is (-sin yaw, 0, -cos yaw), right is (cos yaw, 0, -sin yaw)
  return {
    x: pos.x + s * (-Math.sin(yaw) * f + Math.cos(yaw) * r),
    y: pos.y,
    z: pos.z + s * (-Math.cos(yaw) * f - Math.sin(yaw) * r),
  };
}

const KEYS = {
  KeyW: ["forward", 1],
  ArrowUp: ["forward", 1],
  KeyS: ["forward", -1],
  ArrowDown: ["forward", -1],
  KeyD: ["right", 1],
  ArrowRight: ["right", 1],
  KeyA: ["right", -1],
  ArrowLeft: ["right", -1],
};

/**
 * @param {EventTarget | null} t
 * @returns {boolean} whether typing goes there (keys are the form's then)
 */
function typing(t) {
  const el = /** @type {HTMLElement | null} */ (t);
  return !!el && (el.tagName === "INPUT" || el.tagName === "SELECT" || el.tagName === "TEXTAREA" || el.isContentEditable);
}

/**
 * The desktop camera: a person whose eyes are {@link EYE_HEIGHT} above the
 * floor, walking and looking. `onSelect` is called for a click (under pointer
 * lock, or where pointer lock is not to be had) and for E.
 */
export class DesktopControls {
  /**
   * @param {HTMLElement} element the canvas (mouse input, pointer lock)
   * @param {{onSelect: () => void, eyeHeight?: number, speed?: number, sensitivity?: number}} opts
   */
  constructor(element, opts) {
    this.element = element;
    this.onSelect = opts.onSelect;
    this.speed = opts.speed ?? WALK_SPEED;
    this.sensitivity = opts.sensitivity ?? 0.0025;
    /** @type {Vec3} */
    this.position = { x: 0, y: opts.eyeHeight ?? EYE_HEIGHT, z: 0 };
    this.yaw = 0;
    /** looking a little down, at the floor a few metres ahead */
    this.pitch = -0.35;
    this.enabled = true;
    /** @type {Set<string>} */
    this.down = new Set();
    /** @type {{x: number, z: number, resolve: () => void} | null} */
    this.goal = null;
    this.lockFailed = typeof element.requestPointerLock !== "function";
    /** @type {{x: number, y: number, moved: number} | null} */
    this.press = null;
    this.listeners = /** @type {Array<[EventTarget, string, (e: any) => void]>} */ ([]);
    this.listen(window, "keydown", (e) => this.keydown(e));
    this.listen(window, "keyup", (e) => this.down.delete(e.code));
    this.listen(window, "blur", () => this.down.clear());
    this.listen(element, "mousedown", (e) => {
      if (e.button === 0) this.press = { x: e.clientX, y: e.clientY, moved: 0 };
    });
    this.listen(window, "mousemove", (e) => this.mousemove(e));
    this.listen(window, "mouseup", (e) => this.mouseup(e));
    this.listen(document, "pointerlockerror", () => {
      this.lockFailed = true;
    });
  }

  /**
   * @private
   * @param {EventTarget} target
   * @param {string} name
   * @param {(e: any) => void} fn
   */
  listen(target, name, fn) {
    target.addEventListener(name, fn);
    this.listeners.push([target, name, fn]);
  }

  dispose() {
    for (const [t, n, f] of this.listeners) t.removeEventListener(n, f);
    this.listeners = [];
  }

  get locked() {
    return document.pointerLockElement === this.element;
  }

  /** @param {KeyboardEvent} e */
  keydown(e) {
    if (!this.enabled || typing(e.target)) return;
    if (e.code === "KeyE") {
      if (!e.repeat) this.onSelect();
      e.preventDefault();
      return;
    }
    if (e.code in KEYS) {
      this.down.add(e.code);
      e.preventDefault();
    }
  }

  /** @param {MouseEvent} e */
  mousemove(e) {
    if (!this.enabled) return;
    if (this.locked) {
      this.look(e.movementX, e.movementY);
    } else if (this.press && e.buttons & 1) {
      this.press.moved += Math.abs(e.movementX) + Math.abs(e.movementY);
      this.look(e.movementX, e.movementY);
    }
  }

  /** @param {MouseEvent} e */
  mouseup(e) {
    const p = this.press;
    this.press = null;
    if (!this.enabled || !p || e.button !== 0 || p.moved > 6) return;
    if (this.locked || this.lockFailed) {
      this.onSelect();
      return;
    }
    try {
      const r = /** @type {any} */ (this.element.requestPointerLock());
      if (r && typeof r.catch === "function") {
        r.catch(() => {
          this.lockFailed = true;
        });
      }
    } catch {
      this.lockFailed = true;
    }
  }

  /**
   * Turn the view by a mouse movement (pixels).
   * @param {number} dx
   * @param {number} dy
   */
  look(dx, dy) {
    this.yaw -= dx * this.sensitivity;
    this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch - dy * this.sensitivity));
  }

  /** @returns {Quat} the camera's orientation */
  quaternion() {
    return qYawPitch(this.yaw, this.pitch);
  }

  /**
   * Walk (as the keys would, at walking speed) to (x, z) on the floor.
   * @param {number} x
   * @param {number} z
   * @returns {Promise<void>} on arrival
   */
  walkTo(x, z) {
    if (this.goal) this.goal.resolve();
    return new Promise((resolve) => {
      this.goal = { x, z, resolve };
    });
  }

  /**
   * Turn to look at a point.
   * @param {Vec3} target
   */
  lookAt(target) {
    const dx = target.x - this.position.x;
    const dy = target.y - this.position.y;
    const dz = target.z - this.position.z;
    this.yaw = Math.atan2(-dx, -dz);
    this.pitch = Math.atan2(dy, Math.hypot(dx, dz));
  }

  /**
   * Advance by `dt` seconds.
   * @param {number} dt
   */
  update(dt) {
    if (!this.enabled) return;
    const move = { forward: 0, right: 0 };
    for (const code of this.down) {
      const k = /** @type {Record<string, [string, number]>} */ (KEYS)[code];
      if (k) move[/** @type {"forward" | "right"} */ (k[0])] += k[1];
    }
    if (move.forward || move.right) {
      this.position = walkStep(this.position, this.yaw, move, dt, this.speed);
    } else if (this.goal) {
      const g = this.goal;
      const dx = g.x - this.position.x;
      const dz = g.z - this.position.z;
      const d = Math.hypot(dx, dz);
      const s = this.speed * dt;
      if (d <= s) {
        this.position = { x: g.x, y: this.position.y, z: g.z };
        this.goal = null;
        g.resolve();
      } else {
        this.position = { x: this.position.x + (dx / d) * s, y: this.position.y, z: this.position.z + (dz / d) * s };
      }
    }
  }
}
