// @ts-check
/**
 * A rosbridge v2 client over the browser's WebSocket: the ops a headset app
 * needs (advertise, publish, subscribe, call_service; the server's publish,
 * service_response, fragment and status), JSON text frames, and a
 * reconnection with backoff that advertises and subscribes again.
 *
 * Why not roslibjs: its current release (roslib 2.x) is an ES module with
 * bare imports of five more packages (bson, cbor2, eventemitter3, fast-png,
 * uuid, and theirs), which a page without a build step would have to vendor
 * and map one by one; the protocol this app speaks is a few JSON objects.
 *
 * @module rosbridge
 */

/** A failed service call: `values` are what the server answered (the response's fields with `reason`). */
export class ServiceError extends Error {
  /**
   * @param {string} service
   * @param {unknown} values
   */
  constructor(service, values) {
    const why =
      values && typeof values === "object" && "reason" in values
        ? String(/** @type {{reason: unknown}} */ (values).reason)
        : String(values);
    super(`${service}: ${why}`);
    this.name = "ServiceError";
    this.service = service;
    this.values = values;
  }
}

/**
 * The delay before reconnection attempt `attempt` (0 the first): doubling
 * from `minMs` up to `maxMs`, between 50% and 100% of that (jitter, so that
 * many headsets dropped together do not come back together).
 * @param {number} attempt
 * @param {number} [minMs]
 * @param {number} [maxMs]
 * @param {number} [rand] a number in [0, 1)
 * @returns {number} milliseconds
 */
export function backoffDelay(attempt, minMs = 500, maxMs = 10000, rand = Math.random()) {
  const full = Math.min(maxMs, minMs * 2 ** Math.max(0, Math.min(attempt, 30)));
  return Math.round(full * (0.5 + 0.5 * rand));
}

/**
 * The rosbridge ops of one WebSocket frame: a JSON object (in a text or a
 * binary frame). Anything else gives no op.
 * @param {string | ArrayBuffer | Uint8Array} data
 * @returns {Array<Record<string, any>>}
 */
export function parseFrame(data) {
  let text;
  if (typeof data === "string") text = data;
  else text = new TextDecoder().decode(data instanceof ArrayBuffer ? new Uint8Array(data) : data);
  let doc;
  try {
    doc = JSON.parse(text);
  } catch {
    return [];
  }
  if (Array.isArray(doc)) return doc.filter((d) => d && typeof d === "object" && typeof d.op === "string");
  return doc && typeof doc === "object" && typeof doc.op === "string" ? [doc] : [];
}

/** Reassembles `fragment` ops (rosbridge splits large messages into them). */
export class Defragmenter {
  constructor() {
    /** @type {Map<string, {total: number, parts: string[], got: number}>} */
    this.pending = new Map();
  }

  /**
   * @param {{id: string, data: string, num: number, total: number}} op
   * @returns {Record<string, any> | null} the whole op once every fragment came
   */
  add(op) {
    const id = String(op.id);
    let p = this.pending.get(id);
    if (!p || p.total !== op.total) {
      p = { total: op.total, parts: new Array(op.total), got: 0 };
      this.pending.set(id, p);
      if (this.pending.size > 16) this.pending.delete(this.pending.keys().next().value ?? "");
    }
    if (op.num < 0 || op.num >= p.total) return null;
    if (p.parts[op.num] === undefined) p.got += 1;
    p.parts[op.num] = op.data;
    if (p.got < p.total) return null;
    this.pending.delete(id);
    const ops = parseFrame(p.parts.join(""));
    return ops.length ? ops[0] : null;
  }
}

/**
 * @typedef {object} ClientOptions
 * @property {string} url ws:// or wss://, with the token in its query where one is needed
 * @property {typeof WebSocket} [WebSocketImpl] the WebSocket class (tests may give another)
 * @property {number} [minDelayMs] the first reconnection delay
 * @property {number} [maxDelayMs] the longest
 * @property {number} [callTimeoutMs] a service call not answered by then fails
 */

/**
 * @typedef {object} Subscription
 * @property {string} topic
 * @property {string} type
 * @property {(msg: any) => void} callback
 * @property {string} id
 * @property {number} queueLength
 */

/**
 * One rosbridge connection that reconnects by itself.
 *
 * Events (`on(name, fn)`): `open` (after the subscriptions are sent again),
 * `close` ({code, reason, delayMs}: the next attempt's delay), `status`
 * (a server's status op).
 */
export class RosbridgeClient {
  /** @param {ClientOptions} opts */
  constructor(opts) {
    this.url = opts.url;
    this.WebSocketImpl = opts.WebSocketImpl || WebSocket;
    this.minDelayMs = opts.minDelayMs ?? 500;
    this.maxDelayMs = opts.maxDelayMs ?? 10000;
    this.callTimeoutMs = opts.callTimeoutMs ?? 10000;
    /** @type {WebSocket | null} */
    this.ws = null;
    this.connected = false;
    this.stopped = true;
    this.attempt = 0;
    /** how many times a connection opened */
    this.opens = 0;
    /** messages published while not connected (dropped) */
    this.dropped = 0;
    /** @type {ReturnType<typeof setTimeout> | null} */
    this.timer = null;
    this.counter = 0;
    /** @type {Map<string, string>} topic -> type */
    this.advertised = new Map();
    /** @type {Map<string, Subscription[]>} */
    this.subscriptions = new Map();
    /** @type {Map<string, {service: string, resolve: (v: any) => void, reject: (e: Error) => void, timer: ReturnType<typeof setTimeout>}>} */
    this.calls = new Map();
    /** @type {Record<string, Array<(arg: any) => void>>} */
    this.handlers = { open: [], close: [], status: [] };
    this.defrag = new Defragmenter();
  }

  /**
   * @param {"open" | "close" | "status"} name
   * @param {(arg: any) => void} fn
   */
  on(name, fn) {
    this.handlers[name].push(fn);
  }

  /**
   * @param {string} name
   * @param {unknown} [arg]
   */
  emit(name, arg) {
    for (const fn of this.handlers[name] || []) {
      try {
        fn(arg);
      } catch (err) {
        console.warn(`rosbridge: a ${name} handler failed:`, err);
      }
    }
  }

  /** Connect (and keep reconnecting until {@link close}). */
  connect() {
    this.stopped = false;
    this.open();
  }

  /** @private */
  open() {
    if (this.stopped) return;
    let ws;
    try {
      ws = new this.WebSocketImpl(this.url);
    } catch (err) {
      this.closed(0, err instanceof Error ? err.message : String(err));
      return;
    }
    this.ws = ws;
    ws.binaryType = "arraybuffer";
    ws.onopen = () => {
      if (this.ws !== ws) return;
      this.connected = true;
      this.attempt = 0;
      this.opens += 1;
      for (const [topic, type] of this.advertised) this.send({ op: "advertise", topic, type });
      for (const subs of this.subscriptions.values()) for (const s of subs) this.send(this.subscribeOp(s));
      this.emit("open");
    };
    ws.onmessage = (ev) => {
      if (this.ws === ws) for (const op of parseFrame(ev.data)) this.receive(op);
    };
    ws.onerror = () => {}; // a close event follows
    ws.onclose = (ev) => {
      if (this.ws === ws) this.closed(ev.code, ev.reason);
    };
  }

  /**
   * @private
   * @param {number} code
   * @param {string} reason
   */
  closed(code, reason) {
    this.ws = null;
    const was = this.connected;
    this.connected = false;
    for (const [id, c] of this.calls) {
      clearTimeout(c.timer);
      c.reject(new Error(`${c.service}: connection lost`));
      this.calls.delete(id);
    }
    let delayMs = 0;
    if (!this.stopped) {
      delayMs = backoffDelay(this.attempt, this.minDelayMs, this.maxDelayMs);
      this.attempt += 1;
      this.timer = setTimeout(() => {
        this.timer = null;
        this.open();
      }, delayMs);
    }
    this.emit("close", { code, reason, delayMs, wasConnected: was, attempt: this.attempt });
  }

  /** Close for good (no reconnection). */
  close() {
    this.stopped = true;
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
    const ws = this.ws;
    if (ws) {
      this.closed(1000, "closed");
      ws.close();
    }
  }

  /**
   * Drop the connection as a network loss would (it reconnects by itself).
   * For tests and for a watchdog.
   */
  drop() {
    const ws = this.ws;
    if (ws) {
      this.closed(4000, "dropped");
      ws.close();
    }
  }

  /**
   * @private
   * @param {Record<string, any>} op
   * @returns {boolean} whether it was sent
   */
  send(op) {
    const ws = this.ws;
    if (!ws || !this.connected || ws.readyState !== 1) return false;
    ws.send(JSON.stringify(op));
    return true;
  }

  /**
   * @private
   * @param {Subscription} s
   */
  subscribeOp(s) {
    /** @type {Record<string, any>} */
    const op = { op: "subscribe", id: s.id, topic: s.topic, type: s.type };
    if (s.queueLength > 0) op.queue_length = s.queueLength;
    return op;
  }

  /**
   * @private
   * @param {Record<string, any>} op
   */
  receive(op) {
    switch (op.op) {
      case "publish": {
        for (const s of this.subscriptions.get(op.topic) || []) {
          try {
            s.callback(op.msg);
          } catch (err) {
            console.warn(`rosbridge: the subscriber of ${op.topic} failed:`, err);
          }
        }
        break;
      }
      case "service_response": {
        const c = this.calls.get(String(op.id));
        if (!c) break;
        this.calls.delete(String(op.id));
        clearTimeout(c.timer);
        if (op.result === false) c.reject(new ServiceError(c.service, op.values));
        else c.resolve(op.values ?? {});
        break;
      }
      case "fragment": {
        const whole = this.defrag.add(/** @type {any} */ (op));
        if (whole) this.receive(whole);
        break;
      }
      case "status":
        this.emit("status", op);
        break;
      default:
        break; // ops a headset app does not take (call_service for advertised services, ...)
    }
  }

  /**
   * Advertise a topic (again after every reconnection).
   * @param {string} topic
   * @param {string} type
   */
  advertise(topic, type) {
    if (this.advertised.get(topic) === type) return;
    this.advertised.set(topic, type);
    this.send({ op: "advertise", topic, type });
  }

  /**
   * Publish on a topic (advertise it first). Not connected: dropped and counted.
   * @param {string} topic
   * @param {Record<string, any>} msg
   * @returns {boolean} whether it was sent
   */
  publish(topic, msg) {
    const sent = this.send({ op: "publish", topic, msg });
    if (!sent) this.dropped += 1;
    return sent;
  }

  /**
   * Subscribe (again after every reconnection).
   * @param {string} topic
   * @param {string} type
   * @param {(msg: any) => void} callback
   * @param {{queueLength?: number}} [opts]
   * @returns {() => void} unsubscribes
   */
  subscribe(topic, type, callback, opts = {}) {
    this.counter += 1;
    /** @type {Subscription} */
    const s = { topic, type, callback, id: `subscribe:${topic}:${this.counter}`, queueLength: opts.queueLength ?? 0 };
    const list = this.subscriptions.get(topic) || [];
    list.push(s);
    this.subscriptions.set(topic, list);
    this.send(this.subscribeOp(s));
    return () => {
      const now = (this.subscriptions.get(topic) || []).filter((x) => x !== s);
      if (now.length) this.subscriptions.set(topic, now);
      else this.subscriptions.delete(topic);
      this.send({ op: "unsubscribe", id: s.id, topic });
    };
  }

  /**
   * Call a service. Resolves with the response's values; rejects with a
   * {@link ServiceError} (the server said no: its values say why) or an
   * Error (not connected, connection lost, no answer in time).
   * @param {string} service
   * @param {Record<string, any>} [args]
   * @param {{timeoutMs?: number}} [opts]
   * @returns {Promise<Record<string, any>>}
   */
  call(service, args = {}, opts = {}) {
    this.counter += 1;
    const id = `call_service:${service}:${this.counter}`;
    return new Promise((resolve, reject) => {
      if (!this.send({ op: "call_service", id, service, args })) {
        reject(new Error(`${service}: not connected`));
        return;
      }
      const timer = setTimeout(() => {
        this.calls.delete(id);
        reject(new Error(`${service}: no answer`));
      }, opts.timeoutMs ?? this.callTimeoutMs);
      this.calls.set(id, { service, resolve, reject, timer });
    });
  }
}
