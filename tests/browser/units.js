// The headset app's pure modules, checked inside Chromium (the runtime they
// are for). Evaluated by test_app_units.py as one async function: it returns
// {check name: "" (passed) or what went wrong}.
async () => {
  const THREE = await import("three");
  const ax = await import("/app/axes.js");
  const ctl = await import("/app/controls.js");
  const rb = await import("/app/rosbridge.js");
  const xr = await import("/app/xr.js");
  const app = await import("/app/app.js");
  const scene = await import("/app/scene.js");

  const out = {};
  const near = (a, b, eps = 1e-9) => Math.abs(a - b) <= eps;
  const nearV = (a, b, eps = 1e-9) => near(a.x, b.x, eps) && near(a.y, b.y, eps) && near(a.z, b.z, eps);
  const sameRot = (a, b, eps = 1e-9) => Math.abs(Math.abs(a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w) - 1) <= eps;
  const fmt = (v) => JSON.stringify(v);
  let seed = 7;
  const rand = () => ((seed = (seed * 16807) % 2147483647) / 2147483647);
  const randQuat = () => ax.normalizeQuaternion({ x: rand() - 0.5, y: rand() - 0.5, z: rand() - 0.5, w: rand() - 0.5 });
  const check = async (name, fn) => {
    try {
      const r = await fn();
      out[name] = r === true || r === undefined ? "" : String(r);
    } catch (err) {
      out[name] = `threw ${err && err.stack ? err.stack : err}`;
    }
  };

  // three's own matrix of the axes map M: columns are the images of ROS x, y, z
  const M = new THREE.Matrix4().makeBasis(
    new THREE.Vector3(0, 0, -1),
    new THREE.Vector3(-1, 0, 0),
    new THREE.Vector3(0, 1, 0),
  );

  await check("axes: ROS x forward, y left, z up are three's -z, -x, y", () => {
    const cases = [
      [{ x: 1, y: 0, z: 0 }, { x: 0, y: 0, z: -1 }],
      [{ x: 0, y: 1, z: 0 }, { x: -1, y: 0, z: 0 }],
      [{ x: 0, y: 0, z: 1 }, { x: 0, y: 1, z: 0 }],
    ];
    for (const [r, t] of cases) {
      if (!nearV(ax.rosToThreePosition(r), t)) return `${fmt(r)} -> ${fmt(ax.rosToThreePosition(r))}`;
      if (!nearV(ax.threeToRosPosition(t), r)) return `${fmt(t)} -> ${fmt(ax.threeToRosPosition(t))}`;
      const v = new THREE.Vector3(r.x, r.y, r.z).applyMatrix4(M);
      if (!nearV(v, t)) return `three's M disagrees for ${fmt(r)}`;
    }
    for (let i = 0; i < 50; i++) {
      const p = { x: rand() * 10 - 5, y: rand() * 10 - 5, z: rand() * 3 };
      if (!nearV(ax.threeToRosPosition(ax.rosToThreePosition(p)), p)) return `round trip of ${fmt(p)}`;
    }
  });

  await check("axes: a rotation turns as M R M^-1, and back", () => {
    const Minv = M.clone().invert();
    for (let i = 0; i < 50; i++) {
      const q = randQuat();
      const R = new THREE.Matrix4().makeRotationFromQuaternion(new THREE.Quaternion(q.x, q.y, q.z, q.w));
      const want = new THREE.Quaternion().setFromRotationMatrix(M.clone().multiply(R).multiply(Minv));
      const got = ax.rosToThreeQuaternion(q);
      if (!sameRot(got, want, 1e-9)) return `${fmt(q)}: ${fmt(got)} != ${fmt(want)}`;
      if (!sameRot(ax.threeToRosQuaternion(got), q, 1e-12)) return `round trip of ${fmt(q)}`;
    }
  });

  await check("axes: MODEL_BASIS is M (a z-up model stands up in three)", () => {
    const q = new THREE.Quaternion(ax.MODEL_BASIS.x, ax.MODEL_BASIS.y, ax.MODEL_BASIS.z, ax.MODEL_BASIS.w);
    const want = new THREE.Quaternion().setFromRotationMatrix(M);
    if (!sameRot(q, want)) return `${fmt(q)} != ${fmt(want)}`;
    const up = new THREE.Vector3(0, 0, 1).applyQuaternion(q);
    if (!nearV(up, { x: 0, y: 1, z: 0 }, 1e-12)) return `model z goes to ${fmt(up)}`;
  });

  await check("axes: a camera's heading in three is the head's yaw in ROS, looking along ROS x", () => {
    for (const yaw of [0, 0.5, -1.2, 3.0]) {
      const q = ax.threeToRosQuaternion(ctl.qYawPitch(yaw, 0));
      const rosYaw = Math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
      if (!near(Math.atan2(Math.sin(rosYaw - yaw), Math.cos(rosYaw - yaw)), 0, 1e-9)) return `yaw ${yaw}: ROS yaw ${rosYaw}`;
    }
    // looking down (pitch < 0 in three) is a positive ROS pitch (about y, x forward turning to -z)
    const q = ax.threeToRosQuaternion(ctl.qYawPitch(0, -0.4));
    const R = new THREE.Matrix4().makeRotationFromQuaternion(new THREE.Quaternion(q.x, q.y, q.z, q.w));
    const fwd = new THREE.Vector3(1, 0, 0).applyMatrix4(R);
    if (!(fwd.z < -0.3 && fwd.x > 0.9)) return `forward ${fmt(fwd)}`;
  });

  await check("axes: pose messages both ways", () => {
    const msg = { position: { x: 1, y: 2, z: 0.75 }, orientation: { x: 0, y: 0, z: Math.sin(0.3), w: Math.cos(0.3) } };
    const t = ax.threePoseFromMsg(msg);
    const back = ax.poseMsgFromThree(t.position, t.quaternion);
    if (!nearV(back.position, msg.position)) return fmt(back);
    if (!sameRot(back.orientation, msg.orientation)) return fmt(back);
    const zero = ax.threePoseFromMsg({ position: { x: 1 } });
    if (!(zero.quaternion.w === 1 && zero.position.z === -1)) return `defaults ${fmt(zero)}`;
    const st = ax.poseStampedFromThree({ x: 0, y: 1.6, z: 0 }, { x: 0, y: 0, z: 0, w: 2 }, 1700000000123.5);
    if (st.header.stamp.secs !== 1700000000 || st.header.stamp.nsecs !== 123500000) return fmt(st.header);
    if (!near(st.pose.orientation.w, 1) || !near(st.pose.position.z, 1.6)) return fmt(st.pose);
  });

  await check("controls: picking within reach, nearest in angle; beyond reach is said so", () => {
    const eye = { x: 0, y: 1.6, z: 0 };
    const down = ax.rosToThreePosition({ x: 0.6, y: 0, z: -1.5 });
    const n = Math.hypot(down.x, down.y, down.z);
    const dir = { x: down.x / n, y: down.y / n, z: down.z / n };
    const at = (x, y, z) => ax.rosToThreePosition({ x, y, z });
    const c = [
      { id: "ahead", center: at(0.6, 0, 0.1), radius: 0.05 },
      { id: "aside", center: at(0.6, 0.4, 0.1), radius: 0.05 },
      { id: "behind", center: at(-0.6, 0, 0.1), radius: 0.05 },
    ];
    const t = ctl.pickTarget(eye, dir, c, 1.0);
    if (!t || t.id !== "ahead" || !(t.distance < 0.61)) return `got ${fmt(t)}`;
    const far = ctl.pickTarget(eye, dir, [{ id: "far", center: at(0.6, 0, 0.1), radius: 0.05 }], 0.5);
    if (!far || far.id !== "far" || !(far.distance > 0.5)) return `far ${fmt(far)}`;
    if (ctl.pickTarget(eye, dir, [c[2]], 1.0) !== null) return "picked what is behind";
    if (!near(ctl.floorDistance({ x: 0, y: 1.6, z: 0 }, { x: 0.3, y: 0, z: 0.4 }), 0.5)) return "floor distance";
  });

  await check("controls: a carried hologram keeps its offset in front of the head, upright", () => {
    const cam = { x: 0.2, y: 1.6, z: -0.1 };
    const camQ = ctl.qYawPitch(0.3, -0.5);
    const fwd = ctl.qRotate(camQ, { x: 0, y: 0, z: -0.6 });
    const holo = { x: cam.x + fwd.x, y: cam.y + fwd.y, z: cam.z + fwd.z };
    const holoQ = ctl.qYaw(1.0);
    const off = ctl.grabOffset(cam, camQ, holo, holoQ);
    const same = ctl.carriedPose(cam, camQ, off);
    if (!nearV(same.position, holo, 1e-9) || !sameRot(same.quaternion, holoQ, 1e-9)) return `not where it was: ${fmt(same)}`;
    // turn the head by 0.7 rad and look up: the hologram turns about the vertical only
    const q2 = ctl.qYawPitch(1.0, 0.1);
    const moved = ctl.carriedPose(cam, q2, off);
    const d = Math.hypot(moved.position.x - cam.x, moved.position.y - cam.y, moved.position.z - cam.z);
    if (!near(d, 0.6, 1e-9)) return `distance ${d}`;
    const upright = new THREE.Vector3(0, 1, 0).applyQuaternion(
      new THREE.Quaternion(moved.quaternion.x, moved.quaternion.y, moved.quaternion.z, moved.quaternion.w),
    );
    if (!nearV(upright, { x: 0, y: 1, z: 0 }, 1e-9)) return `tilted: up is ${fmt(upright)}`;
    if (!near(ctl.yawOf(moved.quaternion), 1.7, 1e-9)) return `yaw ${ctl.yawOf(moved.quaternion)}`;
    // grabbed from afar (the floor, 1.8 m from the eyes): it comes to HOLD_MAX
    const far = ctl.grabOffset({ x: 0, y: 1.6, z: 0 }, ctl.qYawPitch(0, -1.1), { x: 0, y: 0, z: -0.8 }, ctl.qYaw(0));
    const len = Math.hypot(far.position.x, far.position.y, far.position.z);
    if (!near(len, ctl.HOLD_MAX, 1e-9)) return `held at ${len}`;
  });

  await check("controls: walking and looking", () => {
    const p = ctl.walkStep({ x: 0, y: 1.6, z: 0 }, 0, { forward: 1, right: 0 }, 1.0);
    if (!nearV(p, { x: 0, y: 1.6, z: -ctl.WALK_SPEED })) return `forward ${fmt(p)}`;
    const r = ctl.walkStep({ x: 0, y: 1.6, z: 0 }, Math.PI / 2, { forward: 0, right: 1 }, 1.0);
    if (!nearV(r, { x: 0, y: 1.6, z: -ctl.WALK_SPEED }, 1e-9)) return `right after a quarter turn left ${fmt(r)}`;
    const diag = ctl.walkStep({ x: 0, y: 0, z: 0 }, 0, { forward: 1, right: 1 }, 1.0);
    if (!near(Math.hypot(diag.x, diag.z), ctl.WALK_SPEED, 1e-9)) return "diagonal is faster";
    const canvas = document.createElement("canvas");
    const dc = new ctl.DesktopControls(canvas, { onSelect: () => {} });
    dc.lookAt(ax.rosToThreePosition({ x: 1, y: 0, z: 1.6 }));
    if (!near(dc.yaw, 0) || !near(dc.pitch, 0)) return `look ahead ${dc.yaw} ${dc.pitch}`;
    dc.lookAt(ax.rosToThreePosition({ x: 0, y: 1, z: 0.6 }));
    if (!near(dc.yaw, Math.PI / 2) || !near(dc.pitch, -Math.PI / 4)) return `look left-down ${dc.yaw} ${dc.pitch}`;
    dc.dispose();
  });

  await check("rosbridge: backoff doubles, with jitter, up to the cap", () => {
    for (let a = 0; a < 12; a++) {
      const full = Math.min(10000, 500 * 2 ** a);
      for (const r of [0, 0.5, 0.999]) {
        const d = rb.backoffDelay(a, 500, 10000, r);
        if (d < full / 2 - 1 || d > full) return `attempt ${a}: ${d}`;
      }
    }
  });

  await check("rosbridge: frames and fragments", () => {
    if (fmt(rb.parseFrame('{"op":"publish","topic":"/a","msg":{}}')) !== '[{"op":"publish","topic":"/a","msg":{}}]') return "text";
    const bin = new TextEncoder().encode('{"op":"status","level":"error","msg":"x"}');
    if (rb.parseFrame(bin.buffer)[0].op !== "status") return "binary";
    if (rb.parseFrame("not json").length || rb.parseFrame('{"no":"op"}').length) return "garbage";
    const whole = JSON.stringify({ op: "publish", topic: "/big", msg: { data: "x".repeat(100) } });
    const parts = [whole.slice(0, 30), whole.slice(30, 70), whole.slice(70)];
    const d = new rb.Defragmenter();
    if (d.add({ id: "f", data: parts[2], num: 2, total: 3 }) !== null) return "early";
    if (d.add({ id: "f", data: parts[0], num: 0, total: 3 }) !== null) return "early";
    const got = d.add({ id: "f", data: parts[1], num: 1, total: 3 });
    if (!got || got.topic !== "/big" || got.msg.data.length !== 100) return `reassembled ${fmt(got)}`;
  });

  await check("rosbridge: subscribe, publish, call, refusal, loss and reconnection", async () => {
    const made = [];
    class FakeSocket {
      constructor(url) {
        this.url = url;
        this.readyState = 0;
        this.sent = [];
        made.push(this);
      }
      send(s) {
        this.sent.push(JSON.parse(s));
      }
      close() {
        this.readyState = 3;
        this.onclose && this.onclose({ code: 1006, reason: "" });
      }
      open() {
        this.readyState = 1;
        this.onopen && this.onopen();
      }
      deliver(op) {
        this.onmessage && this.onmessage({ data: JSON.stringify(op) });
      }
    }
    const c = new rb.RosbridgeClient({ url: "ws://x/", WebSocketImpl: FakeSocket, minDelayMs: 5, maxDelayMs: 20 });
    const got = [];
    c.advertise("/h1/head", "geometry_msgs/PoseStamped");
    c.subscribe("/h1/holograms", "tf2_msgs/TFMessage", (m) => got.push(m));
    let opens = 0;
    c.on("open", () => (opens += 1));
    const closes = [];
    c.on("close", (e) => closes.push(e));
    c.connect();
    if (made.length !== 1) return "no socket";
    if (c.publish("/h1/head", {}) || c.dropped !== 1) return "published while connecting";
    made[0].open();
    const ops0 = made[0].sent.map((o) => `${o.op} ${o.topic}`);
    if (fmt(ops0) !== fmt(["advertise /h1/head", "subscribe /h1/holograms"])) return `on open ${fmt(ops0)}`;
    made[0].deliver({ op: "publish", topic: "/h1/holograms", msg: { transforms: [] } });
    if (got.length !== 1) return "not delivered";
    if (!c.publish("/h1/head", { a: 1 })) return "not published";
    const call = c.call("/sarw/claim", { hologram_id: "t" });
    const req = made[0].sent[made[0].sent.length - 1];
    if (req.op !== "call_service" || req.service !== "/sarw/claim") return `call ${fmt(req)}`;
    made[0].deliver({ op: "service_response", id: req.id, service: req.service, result: true, values: { granted: true } });
    if ((await call).granted !== true) return "call result";
    const refused = c.call("/sarw/claim", { hologram_id: "t" });
    const req2 = made[0].sent[made[0].sent.length - 1];
    made[0].deliver({ op: "service_response", id: req2.id, service: req2.service, result: false, values: { granted: false, owner: "r1", reason: "held" } });
    try {
      await refused;
      return "a refusal resolved";
    } catch (err) {
      if (!(err instanceof rb.ServiceError) || err.values.owner !== "r1" || !/held/.test(err.message)) return `refusal ${err}`;
    }
    const lost = c.call("/sarw/list_holograms", {});
    made[0].close(); // the network goes
    try {
      await lost;
      return "a call survived the loss";
    } catch (err) {
      if (!/connection lost/.test(err.message)) return `loss ${err}`;
    }
    if (c.connected || closes.length !== 1 || !closes[0].wasConnected) return `after loss ${fmt(closes)}`;
    await new Promise((r) => setTimeout(r, 40));
    if (made.length !== 2) return `no new socket (${made.length})`;
    made[1].open();
    const ops1 = made[1].sent.map((o) => `${o.op} ${o.topic}`);
    if (fmt(ops1) !== fmt(["advertise /h1/head", "subscribe /h1/holograms"])) return `again ${fmt(ops1)}`;
    if (opens !== 2 || c.opens !== 2) return `opens ${opens}`;
    c.close();
    await new Promise((r) => setTimeout(r, 40));
    if (made.length !== 2) return "reconnected after close()";
  });

  await check("xr: detected meshes as one shape_msgs/Mesh in ROS axes", () => {
    // a triangle 1 m ahead (three -z) moved 2 m up by its mesh space's pose
    const T = new THREE.Matrix4().makeTranslation(0, 2, 0).elements;
    const m = xr.meshMessage([{ vertices: [0, 0, -1, 1, 0, -1, 0, 1, -1], indices: [0, 1, 2], matrix: T }]);
    if (m.vertices.length !== 3 || m.triangles.length !== 1) return fmt(m);
    if (!nearV(m.vertices[0], { x: 1, y: 0, z: 2 }) || !nearV(m.vertices[1], { x: 1, y: -1, z: 2 })) return fmt(m.vertices);
    const two = xr.meshMessage([
      { vertices: [0, 0, 0, 1, 0, 0, 0, 1, 0], indices: [0, 1, 2], matrix: T },
      { vertices: [0, 0, 0, 1, 0, 0, 0, 1, 0], indices: [0, 1, 2, 0, 2, 5], matrix: T },
    ]);
    if (fmt(two.triangles.map((t) => t.vertex_indices)) !== "[[0,1,2],[3,4,5]]") return `indices ${fmt(two.triangles)}`;
    if (xr.meshMessage([{ vertices: new Array(30).fill(0), indices: [], matrix: T }], 5).vertices.length !== 0) return "cap";
    const init = xr.sessionInit(document.body);
    if (fmt(init.requiredFeatures) !== '["local-floor"]' || !init.optionalFeatures.includes("mesh-detection")) return fmt(init);
  });

  await check("app: who, where, and what is shown of a URL", () => {
    const p = app.readParams("?human=h1&token=s3cret&ws=ws://127.0.0.1:9/");
    if (p.human !== "h1" || p.token !== "s3cret" || p.ws !== "ws://127.0.0.1:9/") return fmt(p);
    if (app.chooseHuman("h2", { human: "h1" }) !== "h2") return "the URL first";
    if (app.chooseHuman(null, { human: "h1", headsets: ["h1", "h2"] }) !== "h1") return "the token's";
    if (app.chooseHuman(null, { human: null, headsets: ["alice"] }) !== "alice") return "the only one";
    if (app.chooseHuman(null, { human: null, headsets: ["a", "b"] }) !== null) return "ask";
    if (app.chooseHuman("no spaces", { headsets: [] }) !== null) return "a bad id";
    const u = app.socketUrl({ protocol: "https:", host: "gw.lab:9090" }, null, "t o/k");
    if (!u.startsWith("wss://gw.lab:9090/?token=")) return u;
    if (new URL(u).searchParams.get("token") !== "t o/k") return `token ${u}`;
    if (app.socketUrl({ protocol: "http:", host: "h:1" }, null, "") !== "ws://h:1/") return "plain";
    if (app.redactUrl(u) !== "wss://gw.lab:9090/") return app.redactUrl(u);
    if (scene.ownerColour("") === scene.ownerColour("r1")) return "free and held look alike";
    if (scene.ownerColour("r1", { r1: "#123456" }) !== "#123456") return "the gateway's colours";
  });

  await check("app: the room's mesh as a spatial mesh, ROS axes as given", () => {
    if (app.readParams("?mesh=room").mesh !== "room") return "mesh=room";
    if (app.readParams("").mesh !== null) return "no mesh asked";
    const m = app.rosMeshMessage([0, 0, 0, 1, 0, 0, 0, 1, 2.5], [0, 1, 2, 0, 1, 7]);
    if (m.vertices.length !== 3 || !nearV(m.vertices[2], { x: 0, y: 1, z: 2.5 })) return fmt(m.vertices);
    if (fmt(m.triangles) !== fmt([{ vertex_indices: [0, 1, 2] }])) return `a bad index is left out: ${fmt(m.triangles)}`;
  });

  return out;
}
