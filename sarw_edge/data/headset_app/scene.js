// @ts-check
/**
 * The one scene of both modes: the renderer, the camera, and every hologram
 * (its model, an owner-coloured ring at its base, a label). Desktop mode adds
 * a floor grid, lights and, where the gateway says where it is, the drop zone;
 * in AR the background is the room itself.
 *
 * Poses come and go in ROS axes through {@link module:axes}; models (GLB,
 * written z up) sit under their hologram turned by `MODEL_BASIS`.
 *
 * @module scene
 */

import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { MODEL_BASIS, rosToThreePosition, threePoseFromMsg } from "./axes.js";

/** Colours of owners the gateway does not name: "" (nobody) first, then by a hash of the id. */
const PALETTE = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#bfef45"];
const FREE = "#d0d0d0";

/**
 * The colour of an owner.
 * @param {string} owner "" for nobody
 * @param {Record<string, string>} [colours] the gateway's agent id -> "#rrggbb"
 * @returns {string}
 */
export function ownerColour(owner, colours = {}) {
  if (!owner) return FREE;
  if (colours[owner]) return colours[owner];
  let h = 0;
  for (const ch of owner) h = (h * 31 + ch.charCodeAt(0)) >>> 0;
  return PALETTE[h % PALETTE.length];
}

/**
 * The desktop mode's floor: 20 x 20 m, a line every metre (a texture, which
 * software renderers draw as reliably as any mesh).
 * @returns {THREE.Mesh}
 */
function floor() {
  const c = document.createElement("canvas");
  c.width = c.height = 128;
  const g = /** @type {CanvasRenderingContext2D} */ (c.getContext("2d"));
  g.fillStyle = "#2a2f35";
  g.fillRect(0, 0, 128, 128);
  g.strokeStyle = "#59616b";
  g.lineWidth = 3;
  g.strokeRect(0, 0, 128, 128);
  const tex = new THREE.CanvasTexture(c);
  tex.wrapS = tex.wrapT = THREE.RepeatWrapping;
  tex.repeat.set(20, 20);
  tex.anisotropy = 4;
  tex.colorSpace = THREE.SRGBColorSpace;
  const mesh = new THREE.Mesh(new THREE.PlaneGeometry(20, 20), new THREE.MeshBasicMaterial({ map: tex }));
  mesh.rotation.x = -Math.PI / 2;
  mesh.name = "floor";
  return mesh;
}

/**
 * @typedef {object} HologramView
 * @property {string} id
 * @property {THREE.Group} object its pose (three.js axes)
 * @property {THREE.Group} model the model's frame (ROS axes under MODEL_BASIS)
 * @property {THREE.Mesh} ring
 * @property {THREE.Sprite} label
 * @property {THREE.Line} stem
 * @property {string} owner
 * @property {string} modelHash
 * @property {boolean} loaded its model is shown (not the placeholder)
 * @property {boolean} placed a pose came
 * @property {number} radius bounding radius, metres
 * @property {number} height the model's height, metres
 * @property {boolean} targeted under the crosshair, within reach
 * @property {boolean} held by this app
 * @property {boolean} stale the connection was lost since its last pose
 */

export class Scene {
  /**
   * @param {HTMLElement} parent where the canvas goes
   * @param {{colours?: Record<string, string>, me?: string, modelHeaders?: Record<string, string>, modelUrl?: (hash: string) => string}} [opts]
   */
  constructor(parent, opts = {}) {
    this.colours = opts.colours || {};
    this.me = opts.me || "";
    this.modelUrl = opts.modelUrl || ((h) => `/models/${h}.glb`);
    this.renderer = new THREE.WebGLRenderer({ antialias: true, alpha: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setSize(parent.clientWidth || window.innerWidth, parent.clientHeight || window.innerHeight);
    this.renderer.xr.enabled = true;
    this.renderer.xr.setReferenceSpaceType("local-floor");
    parent.appendChild(this.renderer.domElement);
    this.canvas = this.renderer.domElement;
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(70, this.aspect(parent), 0.05, 100);
    this.scene.add(this.camera);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(2, 5, 3);
    this.scene.add(sun);
    this.desktopOnly = new THREE.Group();
    this.desktopOnly.add(floor());
    const axes = new THREE.AxesHelper(0.5); // the world's origin: red ROS -y (three x), green up, blue ROS -x
    axes.position.y = 0.002;
    this.desktopOnly.add(axes);
    /** stems from each hologram down to the floor (desktop mode: where a hologram is, and how high) */
    this.stems = new THREE.Group();
    this.desktopOnly.add(this.stems);
    this.scene.add(this.desktopOnly);
    this.setMode("desktop");
    /** @type {Map<string, HologramView>} */
    this.holograms = new Map();
    this.loader = new GLTFLoader();
    if (opts.modelHeaders) this.loader.setRequestHeader(opts.modelHeaders);
    /** @type {Map<string, Promise<THREE.Object3D | null>>} */
    this.models = new Map();
    this.modelErrors = 0;
    window.addEventListener("resize", () => this.resize(parent));
  }

  /** @param {HTMLElement} parent */
  aspect(parent) {
    const w = parent.clientWidth || window.innerWidth;
    const h = parent.clientHeight || window.innerHeight;
    return w / Math.max(1, h);
  }

  /** @param {HTMLElement} parent */
  resize(parent) {
    if (this.renderer.xr.isPresenting) return;
    this.camera.aspect = this.aspect(parent);
    this.camera.updateProjectionMatrix();
    this.renderer.setSize(parent.clientWidth || window.innerWidth, parent.clientHeight || window.innerHeight);
  }

  /**
   * Desktop (a grey room with a floor grid) or AR (the real room behind).
   * @param {"desktop" | "ar"} mode
   */
  setMode(mode) {
    this.mode = mode;
    this.desktopOnly.visible = mode === "desktop";
    this.scene.background = mode === "desktop" ? new THREE.Color(0x202428) : null;
  }

  /**
   * The drop zone (desktop mode), in ROS axes of this headset's world.
   * @param {{center: number[], size: number[], height?: number, yaw_deg?: number} | null | undefined} zone
   */
  setDropZone(zone) {
    if (!zone || !Array.isArray(zone.center) || !Array.isArray(zone.size)) return;
    const h = Number(zone.height) || 0;
    const geom = new THREE.BoxGeometry(zone.size[0], zone.size[1], Math.max(0.02, h));
    const mat = new THREE.MeshStandardMaterial({ color: 0x8a6a45, transparent: true, opacity: 0.85 });
    const box = new THREE.Mesh(geom, mat);
    const frame = new THREE.Group();
    frame.name = "drop zone";
    frame.quaternion.set(MODEL_BASIS.x, MODEL_BASIS.y, MODEL_BASIS.z, MODEL_BASIS.w);
    const p = rosToThreePosition({ x: zone.center[0], y: zone.center[1], z: 0 });
    frame.position.set(p.x, p.y, p.z);
    box.position.set(0, 0, Math.max(0.02, h) / 2);
    box.rotation.z = ((Number(zone.yaw_deg) || 0) * Math.PI) / 180;
    frame.add(box);
    this.desktopOnly.add(frame);
  }

  /**
   * The room's mesh (desktop mode): a GLB in ROS axes of this headset's world.
   * @param {string} url
   * @returns {Promise<{vertices: number[], indices: number[]}>} its triangles, ROS axes
   */
  async setRoom(url) {
    const gltf = await this.loader.loadAsync(url);
    const root = gltf.scene;
    root.updateMatrixWorld(true);
    /** @type {number[]} */
    const vertices = [];
    /** @type {number[]} */
    const indices = [];
    const v = new THREE.Vector3();
    root.traverse((/** @type {any} */ o) => {
      if (!o.isMesh) return;
      const pos = o.geometry.attributes.position;
      const base = vertices.length / 3;
      for (let i = 0; i < pos.count; i++) {
        v.fromBufferAttribute(pos, i).applyMatrix4(o.matrixWorld);
        vertices.push(v.x, v.y, v.z);
      }
      const idx = o.geometry.index;
      const n = idx ? idx.count : pos.count;
      for (let t = 0; t < n; t++) indices.push(base + (idx ? idx.getX(t) : t));
      o.material = new THREE.MeshStandardMaterial({
        color: 0xc8c8cd,
        transparent: true,
        opacity: 0.35,
        side: THREE.DoubleSide,
        depthWrite: false,
      });
    });
    const frame = new THREE.Group();
    frame.name = "room";
    frame.quaternion.set(MODEL_BASIS.x, MODEL_BASIS.y, MODEL_BASIS.z, MODEL_BASIS.w);
    frame.add(root);
    this.desktopOnly.add(frame);
    return { vertices, indices };
  }

  /**
   * A label's sprite (its text drawn on a canvas).
   * @param {string} text
   * @param {string} colour
   * @param {string} [sub]
   */
  labelSprite(text, colour, sub = "") {
    const c = document.createElement("canvas");
    c.width = 256;
    c.height = 80;
    const g = /** @type {CanvasRenderingContext2D} */ (c.getContext("2d"));
    g.fillStyle = "rgba(0, 0, 0, 0.6)";
    g.fillRect(0, 0, 256, 80);
    g.fillStyle = colour;
    g.fillRect(0, 0, 10, 80);
    g.fillStyle = "#ffffff";
    g.font = "bold 30px sans-serif";
    g.fillText(text.slice(0, 16), 20, 34);
    g.font = "24px sans-serif";
    g.fillStyle = "#dddddd";
    g.fillText(sub.slice(0, 20), 20, 66);
    const tex = new THREE.CanvasTexture(c);
    tex.colorSpace = THREE.SRGBColorSpace;
    const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: tex, depthTest: false, transparent: true }));
    sprite.scale.set(0.32, 0.1, 1);
    sprite.renderOrder = 10;
    return sprite;
  }

  /**
   * @param {HologramView} v
   */
  refreshLabel(v) {
    const colour = ownerColour(v.owner, this.colours);
    const sub = v.held ? "held by you" : v.owner ? `held by ${v.owner}` : v.targeted ? "E / click: grab" : "";
    const next = this.labelSprite(v.id, colour, sub);
    next.position.copy(v.label.position);
    v.object.remove(v.label);
    v.label.material.map?.dispose();
    v.label.material.dispose();
    v.label = next;
    v.object.add(next);
    const ring = /** @type {THREE.MeshBasicMaterial} */ (v.ring.material);
    ring.color.set(v.held ? "#ffffff" : colour);
    ring.opacity = v.stale ? 0.25 : 0.9;
    v.ring.scale.setScalar(v.targeted || v.held ? 1.35 : 1.0);
  }

  /**
   * Show (or update) a hologram.
   * @param {string} id
   * @param {{pose?: any, owner?: string, modelHash?: string}} info pose: a geometry_msgs/Pose in ROS axes
   * @returns {HologramView}
   */
  upsert(id, info) {
    let v = this.holograms.get(id);
    if (!v) {
      const object = new THREE.Group();
      object.name = `hologram:${id}`;
      object.visible = false;
      const model = new THREE.Group();
      model.quaternion.set(MODEL_BASIS.x, MODEL_BASIS.y, MODEL_BASIS.z, MODEL_BASIS.w);
      object.add(model);
      const placeholder = new THREE.Mesh(
        new THREE.IcosahedronGeometry(0.05, 1),
        new THREE.MeshBasicMaterial({ color: 0x9999ff, wireframe: true }),
      );
      placeholder.position.set(0, 0, 0.05);
      placeholder.name = "placeholder";
      model.add(placeholder);
      const ring = new THREE.Mesh(
        new THREE.RingGeometry(0.09, 0.11, 40),
        new THREE.MeshBasicMaterial({ color: FREE, transparent: true, opacity: 0.9, side: THREE.DoubleSide }),
      );
      ring.position.set(0, 0, 0.003);
      model.add(ring);
      const label = new THREE.Sprite();
      label.position.set(0, 0.25, 0);
      object.add(label);
      const stem = new THREE.Line(
        new THREE.BufferGeometry().setAttribute("position", new THREE.Float32BufferAttribute([0, 0, 0, 0, -1, 0], 3)),
        new THREE.LineBasicMaterial({ color: 0x9aa4ae }),
      );
      stem.visible = false;
      this.stems.add(stem);
      v = {
        id,
        object,
        model,
        ring,
        label,
        stem,
        owner: "",
        modelHash: "",
        loaded: false,
        placed: false,
        radius: 0.06,
        height: 0.1,
        targeted: false,
        held: false,
        stale: false,
      };
      this.holograms.set(id, v);
      this.scene.add(object);
      this.refreshLabel(v);
    }
    let relabel = false;
    if (info.owner !== undefined && info.owner !== v.owner) {
      v.owner = info.owner;
      relabel = true;
    }
    if (info.pose) {
      this.setPose(v, info.pose);
      if (v.stale) {
        v.stale = false;
        relabel = true;
      }
    }
    if (info.modelHash && info.modelHash !== v.modelHash) {
      v.modelHash = info.modelHash;
      this.attachModel(v, info.modelHash);
    }
    if (relabel) this.refreshLabel(v);
    return v;
  }

  /**
   * @param {HologramView} v
   * @param {any} pose a geometry_msgs/Pose, ROS axes
   */
  setPose(v, pose) {
    const t = threePoseFromMsg(pose);
    v.object.position.set(t.position.x, t.position.y, t.position.z);
    v.object.quaternion.set(t.quaternion.x, t.quaternion.y, t.quaternion.z, t.quaternion.w);
    v.placed = true;
    v.object.visible = true;
    this.placeStem(v);
  }

  /**
   * The stem of a hologram: from its base straight down to the floor.
   * @param {HologramView} v
   */
  placeStem(v) {
    const p = v.object.position;
    v.stem.position.set(p.x, p.y, p.z);
    v.stem.scale.set(1, Math.max(1e-3, p.y), 1);
    v.stem.visible = p.y > 0.02;
  }

  /** @param {string} id */
  remove(id) {
    const v = this.holograms.get(id);
    if (!v) return;
    this.scene.remove(v.object);
    this.stems.remove(v.stem);
    this.holograms.delete(id);
  }

  /** Every hologram's pose is old now (the connection went). */
  markStale() {
    for (const v of this.holograms.values()) {
      if (!v.stale) {
        v.stale = true;
        this.refreshLabel(v);
      }
    }
  }

  /**
   * The model of `hash`, loaded once and shared.
   * @param {string} hash
   * @returns {Promise<THREE.Object3D | null>}
   */
  model(hash) {
    let p = this.models.get(hash);
    if (!p) {
      p = this.loader
        .loadAsync(this.modelUrl(hash))
        .then((gltf) => /** @type {THREE.Object3D} */ (gltf.scene))
        .catch((err) => {
          this.modelErrors += 1;
          console.warn(`model ${hash.slice(0, 12)}: not loaded (${err && err.message ? err.message : err}); a placeholder is shown`);
          this.models.delete(hash); // tried again with the next hologram that needs it
          return null;
        });
      this.models.set(hash, p);
    }
    return p;
  }

  /**
   * @param {HologramView} v
   * @param {string} hash
   */
  async attachModel(v, hash) {
    const src = await this.model(hash);
    if (!src || v.modelHash !== hash || !this.holograms.has(v.id)) return;
    for (const old of v.model.children.filter((c) => c.name === "placeholder" || c.name === "model")) v.model.remove(old);
    const m = src.clone(true);
    m.name = "model";
    m.updateMatrixWorld(true);
    const box = new THREE.Box3().setFromObject(m); // before it has a parent: in the model's own (ROS) frame
    v.model.add(m);
    const size = box.getSize(new THREE.Vector3());
    v.radius = Math.max(0.03, 0.5 * Math.hypot(size.x, size.y, size.z));
    v.height = Math.max(0.02, box.max.z);
    v.ring.geometry.dispose();
    const r = Math.max(0.06, 0.5 * Math.hypot(size.x, size.y) + 0.03);
    v.ring.geometry = new THREE.RingGeometry(r, r + 0.02, 40);
    v.label.position.set(0, v.height + 0.12, 0);
    v.loaded = true;
  }

  /**
   * A hologram's centre (three.js axes): its model's middle.
   * @param {HologramView} v
   * @returns {{x: number, y: number, z: number}}
   */
  centerOf(v) {
    const c = new THREE.Vector3(0, 0, v.height / 2);
    v.model.localToWorld(c);
    return { x: c.x, y: c.y, z: c.z };
  }

  /**
   * Mark the hologram under the crosshair (one at most).
   * @param {string | null} id
   */
  setTarget(id) {
    for (const v of this.holograms.values()) {
      const t = v.id === id;
      if (t !== v.targeted) {
        v.targeted = t;
        this.refreshLabel(v);
      }
    }
  }

  /**
   * @param {string | null} id the hologram this app holds
   */
  setHeld(id) {
    for (const v of this.holograms.values()) {
      const h = v.id === id;
      if (h !== v.held) {
        v.held = h;
        this.refreshLabel(v);
      }
    }
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }
}
