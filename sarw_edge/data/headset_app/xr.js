// @ts-check
/**
 * WebXR `immersive-ar`: whether the browser offers it, entering and leaving
 * a session (local-floor reference space, `select` to grab and release), the
 * viewer pose of a frame (the head), and the detected meshes of a frame
 * (WebXR mesh detection, where the device has it) as one shape_msgs/Mesh in
 * ROS axes.
 *
 * The scene and the rosbridge path are the desktop mode's: a session only
 * changes where the camera's pose comes from and which input selects.
 *
 * @module xr
 */

import { applyMatrix4, threeToRosPosition } from "./axes.js";

/** At most this many vertices go into one spatial mesh message (the gateway limits a message's size). */
export const MAX_MESH_VERTICES = 60000;

/**
 * @param {Navigator} [nav]
 * @returns {Promise<boolean>} whether an `immersive-ar` session may be asked for
 */
export async function arSupported(nav = navigator) {
  const xr = /** @type {any} */ (nav).xr;
  if (!xr || typeof xr.isSessionSupported !== "function") return false;
  try {
    return Boolean(await xr.isSessionSupported("immersive-ar"));
  } catch {
    return false;
  }
}

/**
 * The session's options: local-floor required; the DOM overlay (the HUD over
 * the view, on phones) and mesh detection optional.
 * @param {HTMLElement | null} overlay
 */
export function sessionInit(overlay) {
  /** @type {Record<string, any>} */
  const init = { requiredFeatures: ["local-floor"], optionalFeatures: ["mesh-detection"] };
  if (overlay) {
    init.optionalFeatures.push("dom-overlay");
    init.domOverlay = { root: overlay };
  }
  return init;
}

/**
 * Enter `immersive-ar` on the scene's renderer.
 * @param {any} renderer a THREE.WebGLRenderer with `xr.enabled`
 * @param {{overlay?: HTMLElement | null, onSelect: () => void, onEnd: () => void, nav?: Navigator}} opts
 * @returns {Promise<any>} the XRSession
 */
export async function enterAR(renderer, opts) {
  const xr = /** @type {any} */ (opts.nav || navigator).xr;
  const session = await xr.requestSession("immersive-ar", sessionInit(opts.overlay || null));
  session.addEventListener("select", () => opts.onSelect());
  session.addEventListener("end", () => opts.onEnd());
  renderer.xr.setReferenceSpaceType("local-floor");
  await renderer.xr.setSession(session);
  return session;
}

/**
 * The viewer's (head's) pose in the reference space, in three.js / WebXR axes.
 * @param {any} frame an XRFrame
 * @param {any} refSpace the local-floor XRReferenceSpace
 * @returns {{position: {x: number, y: number, z: number}, quaternion: {x: number, y: number, z: number, w: number}} | null}
 */
export function viewerPose(frame, refSpace) {
  const pose = frame && refSpace ? frame.getViewerPose(refSpace) : null;
  if (!pose) return null;
  const p = pose.transform.position;
  const o = pose.transform.orientation;
  return { position: { x: p.x, y: p.y, z: p.z }, quaternion: { x: o.x, y: o.y, z: o.z, w: o.w } };
}

/**
 * @typedef {object} MeshPart
 * @property {ArrayLike<number>} vertices x, y, z per vertex, in the mesh's own space
 * @property {ArrayLike<number>} indices three per triangle
 * @property {ArrayLike<number>} matrix the mesh space's pose in the reference space (column-major 4x4)
 */

/**
 * One shape_msgs/Mesh (ROS axes, the headset's world) of several parts, at
 * most `maxVertices` vertices (parts that would go beyond are left out).
 * @param {MeshPart[]} parts
 * @param {number} [maxVertices]
 * @returns {{triangles: Array<{vertex_indices: number[]}>, vertices: Array<{x: number, y: number, z: number}>}}
 */
export function meshMessage(parts, maxVertices = MAX_MESH_VERTICES) {
  /** @type {Array<{x: number, y: number, z: number}>} */
  const vertices = [];
  /** @type {Array<{vertex_indices: number[]}>} */
  const triangles = [];
  for (const part of parts) {
    const n = Math.floor(part.vertices.length / 3);
    if (vertices.length + n > maxVertices) continue;
    const base = vertices.length;
    for (let i = 0; i < n; i++) {
      const w = applyMatrix4(part.matrix, part.vertices[3 * i], part.vertices[3 * i + 1], part.vertices[3 * i + 2]);
      vertices.push(threeToRosPosition(w));
    }
    for (let t = 0; t + 2 < part.indices.length; t += 3) {
      const a = part.indices[t];
      const b = part.indices[t + 1];
      const c = part.indices[t + 2];
      if (a < n && b < n && c < n) triangles.push({ vertex_indices: [base + a, base + b, base + c] });
    }
  }
  return { triangles, vertices };
}

/**
 * The detected meshes of a frame as parts, and the newest change among them
 * (0: none detected; the device has no mesh detection or found nothing).
 * @param {any} frame an XRFrame
 * @param {any} refSpace
 * @returns {{parts: MeshPart[], changed: number}}
 */
export function detectedMeshes(frame, refSpace) {
  const meshes = frame && frame.detectedMeshes;
  /** @type {MeshPart[]} */
  const parts = [];
  let changed = 0;
  if (!meshes) return { parts, changed };
  for (const mesh of meshes) {
    const pose = frame.getPose(mesh.meshSpace, refSpace);
    if (!pose) continue;
    parts.push({ vertices: mesh.vertices, indices: mesh.indices, matrix: pose.transform.matrix });
    changed = Math.max(changed, mesh.lastChangedTime || 0);
  }
  return { parts, changed };
}
