// @ts-check
/**
 * The headset app's wiring: who (the URL, the gateway's config.json, or the
 * login form), the rosbridge connection to the gateway, the scene, the
 * desktop controls or a WebXR session, and `window.sarwApp` (a read-only view
 * of the state, for tests).
 *
 * Topics and services (protocols/ros/README.md), `<h>` the human id:
 * out `/<h>/head` (the camera pose, at most 30 Hz), `/<h>/hologram/<id>` (a
 * carried hologram), `/<h>/release`, `/<h>/spatial_mesh`; in `/<h>/holograms`
 * (TFMessage: every hologram's pose), `/<h>/offers`, `/<h>/refusals`,
 * `/<h>/events`; services `/sarw/list_holograms` (ids, model hashes, owners),
 * `/sarw/claim`, `/sarw/accept`.
 *
 * @module app
 */

import { poseStampedFromThree, rosToThreePosition, threeToRosPosition } from "./axes.js";
import { carriedPose, DesktopControls, grabOffset, pickTarget, qRotate, yawOf } from "./controls.js";
import { Hud, ID_PATTERN } from "./hud.js";
import { RosbridgeClient, ServiceError } from "./rosbridge.js";
import { Scene } from "./scene.js";
import { arSupported, detectedMeshes, enterAR, meshMessage, viewerPose } from "./xr.js";

/** Head poses and carried holograms go out at most this often. */
export const SEND_HZ = 30;
/** The hologram list (owners, new and removed holograms) is asked for this often. */
export const LIST_EVERY_MS = 2000;
/** A spatial mesh goes out at most this often. */
export const MESH_EVERY_MS = 2000;
const TOKEN_KEY = "sarw.token";

// ------------------------------------------------------------------ pure helpers

/**
 * What the page's URL asks for.
 * @param {string} search `location.search`
 * `mesh=room`: publish the room's mesh (the gateway's `/room.glb`) as this
 * headset's spatial mesh, for a headset that has none of its own.
 * @returns {{human: string | null, token: string | null, ws: string | null, mesh: string | null}}
 */
export function readParams(search) {
  const q = new URLSearchParams(search);
  return { human: q.get("human"), token: q.get("token"), ws: q.get("ws"), mesh: q.get("mesh") };
}

/**
 * A shape_msgs/Mesh of triangles already in ROS axes (the room's GLB).
 * @param {ArrayLike<number>} vertices x, y, z per vertex
 * @param {ArrayLike<number>} indices three per triangle
 * @returns {{triangles: Array<{vertex_indices: number[]}>, vertices: Array<{x: number, y: number, z: number}>}}
 */
export function rosMeshMessage(vertices, indices) {
  const n = Math.floor(vertices.length / 3);
  const out = [];
  for (let i = 0; i < n; i++) out.push({ x: vertices[3 * i], y: vertices[3 * i + 1], z: vertices[3 * i + 2] });
  const triangles = [];
  for (let t = 0; t + 2 < indices.length; t += 3) {
    const tri = [indices[t], indices[t + 1], indices[t + 2]];
    if (tri.every((k) => k >= 0 && k < n)) triangles.push({ vertex_indices: tri });
  }
  return { triangles, vertices: out };
}

/**
 * The human this page plays: the URL's, else the one bound to the token, else
 * the gateway's only headset; null: ask.
 * @param {string | null} fromUrl
 * @param {{human?: string | null, headsets?: string[]}} config
 * @returns {string | null}
 */
export function chooseHuman(fromUrl, config) {
  if (fromUrl && ID_PATTERN.test(fromUrl)) return fromUrl;
  if (config.human) return config.human;
  const hs = config.headsets || [];
  return hs.length === 1 ? hs[0] : null;
}

/**
 * The gateway's WebSocket: the page's own origin and port (`wss:` under
 * `https:`), or the `ws` URL parameter (development); the token in its query.
 * @param {{protocol: string, host: string}} loc
 * @param {string | null} override
 * @param {string} token
 * @returns {string}
 */
export function socketUrl(loc, override, token) {
  const u = new URL(override || `${loc.protocol === "https:" ? "wss" : "ws"}://${loc.host}/`);
  if (token) u.searchParams.set("token", token);
  return u.toString();
}

/**
 * A URL with its token taken out (what the page may show).
 * @param {string} url
 */
export function redactUrl(url) {
  try {
    const u = new URL(url);
    u.searchParams.delete("token");
    return u.toString();
  } catch {
    return "(the gateway)";
  }
}

/**
 * The settings a page opened without a gateway's config.json starts from.
 * @returns {{workspace: string, headsets: string[], human: string | null, token_required: boolean, reach_m: number, colours: Record<string, string>, drop_zone?: any, map_worlds?: string[], room?: string | null}}
 */
export function defaultConfig() {
  return { workspace: "", headsets: [], human: null, token_required: false, reach_m: 1.0, colours: {} };
}

/**
 * The gateway's config.json: ok, unauthorized (the token is missing or
 * wrong), or missing (no gateway serves it: the defaults).
 * @param {string} token
 * @returns {Promise<{status: "ok" | "unauthorized" | "missing", config: ReturnType<typeof defaultConfig>}>}
 */
export async function fetchConfig(token) {
  /** @type {Record<string, string>} */
  const headers = token ? { Authorization: `Bearer ${token}` } : {};
  let res;
  try {
    res = await fetch(new URL("config.json", import.meta.url), { headers, cache: "no-store" });
  } catch {
    return { status: "missing", config: defaultConfig() };
  }
  if (res.status === 401) return { status: "unauthorized", config: defaultConfig() };
  if (!res.ok) return { status: "missing", config: defaultConfig() };
  try {
    const doc = await res.json();
    const cfg = { ...defaultConfig(), ...doc };
    cfg.reach_m = Number(cfg.reach_m) > 0 ? Number(cfg.reach_m) : 1.0;
    cfg.headsets = Array.isArray(cfg.headsets) ? cfg.headsets.map(String) : [];
    cfg.colours = cfg.colours && typeof cfg.colours === "object" ? cfg.colours : {};
    return { status: "ok", config: cfg };
  } catch {
    return { status: "missing", config: defaultConfig() };
  }
}

/**
 * A JSON string message's content, or null.
 * @param {any} msg a std_msgs/String
 */
function jsonOf(msg) {
  try {
    const v = JSON.parse(String(msg && msg.data));
    return v && typeof v === "object" ? v : null;
  } catch {
    return null;
  }
}

// ------------------------------------------------------------------ the app

class App {
  /**
   * @param {{human: string, token: string, ws: string | null, mesh?: string | null, config: ReturnType<typeof defaultConfig>, hud: Hud}} o
   */
  constructor(o) {
    this.human = o.human;
    this.config = o.config;
    this.hud = o.hud;
    this.reach = o.config.reach_m;
    this.mode = "desktop";
    /** @type {Record<string, string>} */
    const headers = o.token ? { Authorization: `Bearer ${o.token}` } : {};
    const stage = /** @type {HTMLElement} */ (document.getElementById("stage"));
    this.scene = new Scene(stage, {
      colours: o.config.colours,
      me: o.human,
      modelHeaders: headers,
      modelUrl: (h) => new URL(`../models/${h}.glb`, import.meta.url).toString(),
    });
    /** whether this headset's world is the room's (`map`): then the gateway's room and drop zone are in it */
    this.inMap = (o.config.map_worlds || []).includes(o.human);
    if (this.inMap) this.scene.setDropZone(o.config.drop_zone);
    /** @type {{triangles: any[], vertices: any[]} | null} the room's mesh, to publish as this headset's */
    this.roomMesh = null;
    this.roomUrl =
      this.inMap && o.config.room ? new URL(`..${o.config.room}`, import.meta.url).toString() : null;
    this.publishRoom = o.mesh === "room";
    this.roomSent = 0;
    this.controls = new DesktopControls(this.scene.canvas, { onSelect: () => this.select() });
    this.url = socketUrl(location, o.ws, o.token);
    this.ros = new RosbridgeClient({ url: this.url });
    /** @type {{id: string, offset: import("./controls.js").CarryOffset} | null} */
    this.held = null;
    /** @type {string | null} a claim or accept under way */
    this.pending = null;
    /** @type {Map<string, {hologram_id: string, from_agent: string}>} */
    this.offers = new Map();
    /** @type {string[]} */
    this.events = [];
    /** @type {Array<{hologram_id: string, owner: string, reason: string}>} */
    this.refusals = [];
    /** @type {Set<string> | null} the ids the newest list gave */
    this.listed = null;
    this.listing = false;
    this.listAgain = false;
    /** @type {{id: string, distance: number, angle: number} | null} */
    this.target = null;
    this.fps = 0;
    this.frames = 0;
    this.fpsSince = performance.now();
    this.lastFrame = 0;
    this.lastSend = 0;
    this.lastMesh = 0;
    this.meshChanged = 0;
    /** @type {{firstFrame: number | null, allShown: number | null, connected: number | null}} */
    this.timings = { firstFrame: null, allShown: null, connected: null };
    /** @type {Array<{t: number, id: string, x: number, y: number, z: number}>} moves sent (epoch ms, ROS axes) */
    this.sentMoves = [];
    /** @type {{position: {x: number, y: number, z: number}, quaternion: {x: number, y: number, z: number, w: number}}} */
    this.head = { position: { ...this.controls.position }, quaternion: this.controls.quaternion() };
    /** @type {any} */
    this.xrSession = null;
  }

  /** @param {string} name */
  topic(name) {
    return `/${this.human}/${name}`;
  }

  start() {
    const ros = this.ros;
    ros.advertise(this.topic("head"), "geometry_msgs/PoseStamped");
    ros.advertise(this.topic("release"), "std_msgs/String");
    ros.subscribe(this.topic("holograms"), "tf2_msgs/TFMessage", (m) => this.onTransforms(m));
    ros.subscribe(this.topic("offers"), "std_msgs/String", (m) => this.onOffer(m));
    ros.subscribe(this.topic("refusals"), "std_msgs/String", (m) => this.onRefusal(m));
    ros.subscribe(this.topic("events"), "std_msgs/String", (m) => this.onEvent(m));
    ros.on("open", () => {
      this.timings.connected ??= performance.now();
      this.hud.setBanner("");
      this.showStatus();
      this.list();
      this.sendRoomMesh();
    });
    ros.on("close", (/** @type {{delayMs: number, wasConnected: boolean}} */ e) => {
      if (this.held) this.hud.toast(`connection lost: ${this.held.id} put down`, "info");
      this.held = null;
      this.pending = null;
      this.scene.setHeld(null);
      this.scene.markStale();
      this.offers.clear();
      this.renderOffers();
      this.showStatus();
      const s = (e.delayMs / 1000).toFixed(1);
      this.hud.setBanner(
        e.wasConnected
          ? `Connection to the gateway lost: reconnecting in ${s} s`
          : `No gateway at ${redactUrl(this.url)}: trying again in ${s} s`,
      );
    });
    ros.on("status", (/** @type {any} */ op) => console.warn(`gateway: ${op.level}: ${op.msg}`));
    if (this.roomUrl) this.loadRoom(this.roomUrl);
    else if (this.publishRoom) console.warn("mesh=room: the gateway has no room for this headset (its params.map)");
    ros.connect();
    setInterval(() => {
      if (ros.connected) this.list();
    }, LIST_EVERY_MS);
    this.scene.renderer.setAnimationLoop((/** @type {number} */ t, /** @type {any} */ frame) => this.frame(t, frame));
    arSupported().then((ok) => {
      if (ok) this.hud.showEnterAR(() => this.enterAR());
    });
  }

  /**
   * The gateway's room: shown in the desktop mode, kept to publish.
   * @param {string} url
   */
  loadRoom(url) {
    this.scene
      .setRoom(url)
      .then((tris) => {
        this.roomMesh = rosMeshMessage(tris.vertices, tris.indices);
        this.sendRoomMesh();
      })
      .catch((err) => console.warn(`room: ${err && err.message ? err.message : err}`));
  }

  /** The room's mesh as this headset's spatial mesh, where the page was asked to (once per connection). */
  sendRoomMesh() {
    if (!this.publishRoom || !this.roomMesh || !this.ros.connected) return;
    this.ros.advertise(this.topic("spatial_mesh"), "shape_msgs/Mesh");
    this.ros.publish(this.topic("spatial_mesh"), this.roomMesh);
    this.roomSent += 1;
  }

  // ---------------------------------------------------------------- from the gateway

  /** Ask for the hologram list (once at a time; once more if asked meanwhile). */
  list() {
    if (this.listing) {
      this.listAgain = true;
      return;
    }
    this.listing = true;
    this.ros
      .call("/sarw/list_holograms", {})
      .then((r) => this.onList(r))
      .catch((err) => console.warn(`list_holograms: ${err.message}`))
      .finally(() => {
        this.listing = false;
        if (this.listAgain) {
          this.listAgain = false;
          this.list();
        }
      });
  }

  /** @param {any} r a ListHolograms response */
  onList(r) {
    const seen = new Set();
    for (const h of r.holograms || []) {
      const id = String(h.hologram_id);
      seen.add(id);
      const owner = this.held && this.held.id === id ? this.human : String(h.owner || "");
      this.scene.upsert(id, { owner, modelHash: String(h.model_hash || "") });
    }
    for (const id of [...this.scene.holograms.keys()]) if (!seen.has(id)) this.scene.remove(id);
    if (this.held && !seen.has(this.held.id)) this.held = null;
    this.listed = seen;
    this.showStatus();
  }

  /** @param {any} m a TFMessage: poses in this headset's world, ROS axes */
  onTransforms(m) {
    let unknown = false;
    for (const t of m.transforms || []) {
      const id = String(t.child_frame_id || "");
      if (!id) continue;
      if (!this.scene.holograms.has(id) || !this.scene.holograms.get(id)?.modelHash) unknown = true;
      const pose = { position: t.transform?.translation, orientation: t.transform?.rotation };
      // what this app carries, it shows where it carries it
      this.scene.upsert(id, this.held && this.held.id === id ? {} : { pose });
    }
    if (unknown) this.list();
  }

  /** @param {any} m */
  onOffer(m) {
    const o = jsonOf(m);
    if (!o || !o.hologram_id) return;
    const id = String(o.hologram_id);
    if (o.offered) {
      this.offers.set(id, { hologram_id: id, from_agent: String(o.from_agent || "") });
      this.hud.toast(`${o.from_agent || "?"} offers you ${id}`);
    } else {
      this.offers.delete(id);
    }
    this.renderOffers();
  }

  renderOffers() {
    this.hud.setOffers([...this.offers.values()], (id) => this.accept(id));
  }

  /** @param {any} m */
  onRefusal(m) {
    const r = jsonOf(m);
    if (r) this.refused(String(r.hologram_id || ""), String(r.owner || ""), String(r.reason || ""));
  }

  /**
   * @param {string} id
   * @param {string} owner
   * @param {string} reason
   */
  refused(id, owner, reason) {
    const last = this.refusals[this.refusals.length - 1];
    const item = { hologram_id: id, owner, reason };
    this.refusals.push(item);
    if (this.refusals.length > 50) this.refusals.shift();
    if (last && last.hologram_id === id && last.reason === reason && last.owner === owner) return;
    this.hud.toast(`${id}: refused (${reason || "refused"}${owner ? `, held by ${owner}` : ""})`, "refusal");
    if (owner) this.scene.upsert(id, { owner });
  }

  /** @param {any} m */
  onEvent(m) {
    const text = String(m && m.data !== undefined ? m.data : "");
    if (!text) return;
    this.events.push(text);
    if (this.events.length > 100) this.events.shift();
    this.hud.setEvents(this.events);
    if (/^(collected|uncollected)\b/.test(text)) this.list();
  }

  // ---------------------------------------------------------------- grabbing

  /** Click, E or an XR select: grab what the crosshair points at, or put down what is held. */
  select() {
    if (this.held) {
      this.release();
      return;
    }
    if (this.pending) return;
    const t = this.target;
    if (!t) {
      this.hud.toast("nothing under the crosshair");
      return;
    }
    if (t.distance > this.reach) {
      this.hud.toast(`${t.id} is ${t.distance.toFixed(1)} m away: come within ${this.reach.toFixed(1)} m`);
      return;
    }
    this.take(t.id, "/sarw/claim");
  }

  /** @param {string} id */
  accept(id) {
    if (this.held || this.pending) {
      this.hud.toast("put down what you hold first");
      return;
    }
    this.take(id, "/sarw/accept");
  }

  /**
   * Claim (or accept) a hologram; granted, it follows the head.
   * @param {string} id
   * @param {"/sarw/claim" | "/sarw/accept"} service
   */
  async take(id, service) {
    const v = this.scene.holograms.get(id);
    if (!v) return;
    const offset = grabOffset(this.head.position, this.head.quaternion, v.object.position, v.object.quaternion);
    this.pending = id;
    try {
      const r = await this.ros.call(service, { hologram_id: id, agent_id: "" });
      if (r.granted === false) throw new ServiceError(service, r);
      if (this.pending !== id) return; // the connection went meanwhile
      this.ros.advertise(this.topic(`hologram/${id}`), "geometry_msgs/PoseStamped");
      this.held = { id, offset };
      this.offers.delete(id);
      this.renderOffers();
      this.scene.upsert(id, { owner: this.human });
      this.scene.setHeld(id);
      this.lastSend = 0; // its first pose now
    } catch (err) {
      if (err instanceof ServiceError) {
        const vals = /** @type {any} */ (err.values) || {};
        this.refused(id, String(vals.owner || ""), String(vals.reason || err.message));
      } else {
        this.hud.toast(err instanceof Error ? err.message : String(err));
      }
    } finally {
      if (this.pending === id) this.pending = null;
    }
  }

  /** Put down the hologram held: its last pose, then the release. */
  release() {
    const h = this.held;
    if (!h) return;
    this.sendHeld(performance.timeOrigin + performance.now());
    this.ros.publish(this.topic("release"), { data: h.id });
    this.held = null;
    this.scene.setHeld(null);
    this.scene.upsert(h.id, { owner: "" });
    setTimeout(() => this.list(), 300);
  }

  /** @param {number} now epoch ms */
  sendHeld(now) {
    const h = this.held;
    const v = h && this.scene.holograms.get(h.id);
    if (!h || !v) return;
    const msg = poseStampedFromThree(v.object.position, v.object.quaternion, now);
    if (this.ros.publish(this.topic(`hologram/${h.id}`), msg)) {
      const p = msg.pose.position;
      this.sentMoves.push({ t: now, id: h.id, x: p.x, y: p.y, z: p.z });
      if (this.sentMoves.length > 5000) this.sentMoves.splice(0, 1000);
    }
  }

  // ---------------------------------------------------------------- WebXR

  /** Enter AR (the button hides while a session is asked for or runs: one session at a time). */
  async enterAR() {
    if (this.xrSession || this.hud.arButton.hidden) return;
    this.hud.arButton.hidden = true;
    try {
      this.xrSession = await enterAR(this.scene.renderer, {
        overlay: this.hud.root,
        onSelect: () => this.select(),
        onEnd: () => {
          this.xrSession = null;
          this.mode = "desktop";
          this.scene.setMode("desktop");
          this.controls.enabled = true;
          this.hud.arButton.hidden = false;
          if (this.hud.help) this.hud.help.hidden = false;
          this.showStatus();
        },
      });
      this.mode = "ar";
      this.scene.setMode("ar");
      this.controls.enabled = false;
      if (this.hud.help) this.hud.help.hidden = true;
      this.showStatus();
    } catch (err) {
      this.hud.arButton.hidden = false;
      this.hud.toast(`AR not started: ${err instanceof Error ? err.message : err}`);
    }
  }

  // ---------------------------------------------------------------- every frame

  /**
   * @param {number} t
   * @param {any} frame an XRFrame in a session
   */
  frame(t, frame) {
    const dt = this.lastFrame ? Math.min(0.1, Math.max(0, (t - this.lastFrame) / 1000)) : 0;
    this.lastFrame = t;
    const cam = this.scene.camera;
    const xrPose = frame ? viewerPose(frame, this.scene.renderer.xr.getReferenceSpace()) : null;
    if (xrPose) {
      this.head = xrPose;
    } else if (!frame) {
      this.controls.update(dt);
      this.head = { position: { ...this.controls.position }, quaternion: this.controls.quaternion() };
      cam.position.set(this.head.position.x, this.head.position.y, this.head.position.z);
      const q = this.head.quaternion;
      cam.quaternion.set(q.x, q.y, q.z, q.w);
    }
    this.aim();
    const h = this.held && this.scene.holograms.get(this.held.id);
    if (this.held && h) {
      const p = carriedPose(this.head.position, this.head.quaternion, this.held.offset);
      h.object.position.set(p.position.x, p.position.y, p.position.z);
      h.object.quaternion.set(p.quaternion.x, p.quaternion.y, p.quaternion.z, p.quaternion.w);
      this.scene.placeStem(h);
    }
    const now = performance.timeOrigin + performance.now();
    if (this.ros.connected && now - this.lastSend >= 1000 / SEND_HZ - 2) {
      this.lastSend = now;
      this.ros.publish(this.topic("head"), poseStampedFromThree(this.head.position, this.head.quaternion, now));
      this.sendHeld(now);
    }
    if (frame) this.mesh(frame, now);
    this.scene.render();
    this.count(t);
  }

  /** What the crosshair (the head's view direction) points at. */
  aim() {
    const dir = qRotate(this.head.quaternion, { x: 0, y: 0, z: -1 });
    const cands = [];
    for (const v of this.scene.holograms.values()) {
      if (v.placed && !v.held) cands.push({ id: v.id, center: this.scene.centerOf(v), radius: v.radius });
    }
    const t = pickTarget(this.head.position, dir, cands, this.reach);
    this.target = t;
    this.scene.setTarget(t && t.distance <= this.reach ? t.id : null);
    let hint = "";
    if (this.held) hint = `holding ${this.held.id}: E / click / select to put it down`;
    else if (this.pending) hint = `asking for ${this.pending}…`;
    else if (t && t.distance <= this.reach) hint = `${t.id}: E / click / select to grab`;
    else if (t) hint = `${t.id}: ${t.distance.toFixed(1)} m away (reach ${this.reach.toFixed(1)} m)`;
    this.hud.hint(hint);
  }

  /**
   * The device's detected meshes, when they changed, at most every MESH_EVERY_MS.
   * @param {any} frame
   * @param {number} now
   */
  mesh(frame, now) {
    if (now - this.lastMesh < MESH_EVERY_MS || !this.ros.connected) return;
    const { parts, changed } = detectedMeshes(frame, this.scene.renderer.xr.getReferenceSpace());
    if (!parts.length || changed <= this.meshChanged) return;
    this.lastMesh = now;
    this.meshChanged = changed;
    this.ros.advertise(this.topic("spatial_mesh"), "shape_msgs/Mesh");
    this.ros.publish(this.topic("spatial_mesh"), meshMessage(parts));
  }

  /** @param {number} t */
  count(t) {
    this.timings.firstFrame ??= performance.now();
    if (this.timings.allShown === null && this.listed && this.listed.size) {
      const all = [...this.listed].every((id) => {
        const v = this.scene.holograms.get(id);
        return v && v.placed && v.loaded;
      });
      if (all) this.timings.allShown = performance.now();
    }
    this.frames += 1;
    if (t - this.fpsSince >= 1000) {
      this.fps = (this.frames * 1000) / (t - this.fpsSince);
      this.frames = 0;
      this.fpsSince = t;
      this.showStatus();
    }
  }

  showStatus() {
    this.hud.setStatus({
      human: this.human,
      connected: this.ros.connected,
      fps: this.fps,
      holograms: this.scene.holograms.size,
      mode: this.mode,
    });
  }

  // ---------------------------------------------------------------- for tests

  /** A copy of the state in ROS axes (the headset's world). */
  snapshot() {
    /** @type {Record<string, {position: number[], owner: string, loaded: boolean, stale: boolean, height: number}>} */
    const holograms = {};
    for (const v of this.scene.holograms.values()) {
      if (!v.placed) continue;
      const p = threeToRosPosition(v.object.position);
      holograms[v.id] = { position: [p.x, p.y, p.z], owner: v.owner, loaded: v.loaded, stale: v.stale, height: v.height };
    }
    const hp = threeToRosPosition(this.head.position);
    return {
      connected: this.ros.connected,
      connections: this.ros.opens,
      human: this.human,
      mode: this.mode,
      reach_m: this.reach,
      holograms,
      held: this.held ? this.held.id : null,
      target: this.target && this.target.distance <= this.reach ? this.target.id : null,
      offers: [...this.offers.values()].map((o) => ({ ...o })),
      events: [...this.events],
      refusals: this.refusals.map((r) => ({ ...r })),
      fps: this.fps,
      head: [hp.x, hp.y, hp.z],
      timings: { ...this.timings },
      modelErrors: this.scene.modelErrors,
      inMap: this.inMap,
      room: this.roomMesh ? { vertices: this.roomMesh.vertices.length, triangles: this.roomMesh.triangles.length } : null,
      roomSent: this.roomSent,
    };
  }

  /** The test hooks: they move the camera as the keys and the mouse would, nothing else. */
  debug() {
    return Object.freeze({
      /** Walk to (x, y) on the floor, ROS axes of this headset's world; resolves on arrival. */
      walkTo: (/** @type {number} */ x, /** @type {number} */ y) => {
        const p = rosToThreePosition({ x, y, z: 0 });
        return this.controls.walkTo(p.x, p.z);
      },
      /** Look at (x, y, z), ROS axes. */
      lookAt: (/** @type {number} */ x, /** @type {number} */ y, /** @type {number} */ z) => {
        this.controls.lookAt(rosToThreePosition({ x, y, z }));
      },
      /** The view's heading and pitch, radians (yaw 0: along +x, counter-clockwise; pitch up positive). */
      view: () => ({ yaw: yawOf(this.head.quaternion), pitch: this.controls.pitch }),
      /** The names of what the desktop mode shows besides the holograms (the floor, the room, the drop zone). */
      sceneNames: () => this.scene.desktopOnly.children.map((/** @type {any} */ c) => c.name),
      /** Drop the connection as a network loss would. */
      dropConnection: () => this.ros.drop(),
      /** The moves sent (epoch ms, ROS axes), oldest first. */
      sentMoves: () => this.sentMoves.map((m) => ({ ...m })),
    });
  }
}

/**
 * Start the page: settings, who, then the app (or the login form first).
 * @returns {Promise<void>}
 */
export async function main() {
  const hud = new Hud(/** @type {HTMLElement} */ (document.getElementById("hud")));
  const p = readParams(location.search);
  let token = "";
  if (p.token !== null) {
    token = p.token;
    sessionStorage.setItem(TOKEN_KEY, token);
    const clean = new URL(location.href);
    clean.searchParams.delete("token");
    history.replaceState(null, "", clean.toString()); // the token leaves the address bar
  } else {
    token = sessionStorage.getItem(TOKEN_KEY) || "";
  }
  let got = await fetchConfig(token);
  let human = chooseHuman(p.human, got.config);
  let asked = p.human || "";
  while (got.status === "unauthorized" || !human) {
    const entered = await hud.login({
      headsets: got.config.headsets,
      human: human || asked,
      needToken: got.status === "unauthorized" || got.config.token_required,
      error: got.status === "unauthorized" && token ? "the gateway refused that token" : "",
    });
    asked = entered.human;
    token = entered.token || token;
    got = await fetchConfig(token);
    if (got.status === "unauthorized") {
      sessionStorage.removeItem(TOKEN_KEY);
      human = null;
    } else {
      if (token) sessionStorage.setItem(TOKEN_KEY, token);
      human = entered.human;
    }
  }
  const app = new App({ human, token, ws: p.ws, mesh: p.mesh, config: got.config, hud });
  Object.defineProperty(window, "sarwApp", {
    value: Object.freeze({
      /** The whole state, a copy (ROS axes of this headset's world). */
      get state() {
        return app.snapshot();
      },
      get connected() {
        return app.ros.connected;
      },
      get human() {
        return app.human;
      },
      get holograms() {
        return app.snapshot().holograms;
      },
      get held() {
        return app.held ? app.held.id : null;
      },
      get offers() {
        return app.snapshot().offers;
      },
      get events() {
        return [...app.events];
      },
      get fps() {
        return app.fps;
      },
      debug: app.debug(),
    }),
    writable: false,
    configurable: false,
  });
  app.start();
}
