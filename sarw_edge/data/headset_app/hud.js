// @ts-check
/**
 * The page's HUD (plain DOM over the canvas, and the WebXR DOM overlay where
 * the device has one): the connection banner, who and how fast, the
 * crosshair and what it points at, hand-over offers with their Accept
 * buttons, refusals, the game's events, the login form and the Enter AR
 * button. Text only ever goes in through `textContent`.
 *
 * @module hud
 */

/**
 * @param {string} tag
 * @param {Record<string, string>} [attrs]
 * @param {string} [text]
 * @returns {HTMLElement}
 */
function el(tag, attrs = {}, text = "") {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text) e.textContent = text;
  return e;
}

/** A hologram, human or agent id as the gateway takes it. */
export const ID_PATTERN = /^[A-Za-z0-9_.~-]{1,64}$/;

export class Hud {
  /** @param {HTMLElement} root the overlay element (`#hud`) */
  constructor(root) {
    this.root = root;
    this.banner = /** @type {HTMLElement} */ (root.querySelector("#banner"));
    this.status = /** @type {HTMLElement} */ (root.querySelector("#status"));
    this.hintEl = /** @type {HTMLElement} */ (root.querySelector("#hint"));
    this.offersEl = /** @type {HTMLElement} */ (root.querySelector("#offers"));
    this.eventsEl = /** @type {HTMLElement} */ (root.querySelector("#events"));
    this.toastEl = /** @type {HTMLElement} */ (root.querySelector("#toast"));
    this.arButton = /** @type {HTMLButtonElement} */ (root.querySelector("#enter-ar"));
    /** @type {HTMLElement | null} the desktop mode's keys and mouse, hidden in AR */
    this.help = root.querySelector("#help");
    /** @type {ReturnType<typeof setTimeout> | null} */
    this.toastTimer = null;
    this.lastHint = "";
  }

  /**
   * The banner at the top (connection trouble); "" hides it.
   * @param {string} text
   */
  setBanner(text) {
    this.banner.textContent = text;
    this.banner.hidden = !text;
  }

  /**
   * @param {{human: string, connected: boolean, fps: number, holograms: number, mode: string}} s
   */
  setStatus(s) {
    const conn = s.connected ? "connected" : "not connected";
    this.status.textContent = `${s.human || "?"} · ${conn} · ${s.holograms} holograms · ${s.fps.toFixed(0)} fps · ${s.mode}`;
    this.status.dataset.connected = String(s.connected);
  }

  /** @param {string} text what the crosshair points at, what E does */
  hint(text) {
    if (text === this.lastHint) return;
    this.lastHint = text;
    this.hintEl.textContent = text;
  }

  /**
   * A message for a few seconds (a refusal: `kind` "refusal").
   * @param {string} text
   * @param {"info" | "refusal"} [kind]
   */
  toast(text, kind = "info") {
    this.toastEl.textContent = text;
    this.toastEl.dataset.kind = kind;
    this.toastEl.hidden = false;
    if (this.toastTimer) clearTimeout(this.toastTimer);
    this.toastTimer = setTimeout(() => {
      this.toastEl.hidden = true;
    }, 4000);
  }

  /**
   * The game's events, newest first.
   * @param {string[]} events
   */
  setEvents(events) {
    this.eventsEl.replaceChildren(...events.slice(-6).reverse().map((t) => el("li", {}, t)));
  }

  /**
   * The offers standing, each with its Accept button.
   * @param {Array<{hologram_id: string, from_agent: string}>} offers
   * @param {(hologramId: string) => void} onAccept
   */
  setOffers(offers, onAccept) {
    this.offersEl.replaceChildren(
      ...offers.map((o) => {
        const li = el("li", { "data-hologram": o.hologram_id });
        li.append(el("span", {}, `${o.from_agent || "?"} offers you ${o.hologram_id}`));
        const b = /** @type {HTMLButtonElement} */ (el("button", { type: "button", class: "accept" }, "Accept"));
        b.addEventListener("click", (e) => {
          e.stopPropagation();
          onAccept(o.hologram_id);
        });
        li.append(b);
        return li;
      }),
    );
    this.offersEl.hidden = offers.length === 0;
  }

  /**
   * Offer the Enter AR button.
   * @param {() => void} onClick
   */
  showEnterAR(onClick) {
    this.arButton.hidden = false;
    this.arButton.addEventListener("click", (e) => {
      e.stopPropagation();
      onClick();
    });
  }

  /**
   * The login form: a human id (a select of the gateway's headsets, or a
   * field) and a token. The token field is emptied as soon as it is read.
   * @param {{headsets: string[], human: string, needToken: boolean, error?: string}} opts
   * @returns {Promise<{human: string, token: string}>}
   */
  login(opts) {
    const form = /** @type {HTMLFormElement} */ (this.root.querySelector("#login"));
    const humanBox = /** @type {HTMLElement} */ (form.querySelector("#login-human"));
    const tokenInput = /** @type {HTMLInputElement} */ (form.querySelector("#login-token"));
    const err = /** @type {HTMLElement} */ (form.querySelector("#login-error"));
    /** @type {HTMLInputElement | HTMLSelectElement} */
    let human;
    if (opts.headsets.length) {
      const sel = /** @type {HTMLSelectElement} */ (el("select", { id: "login-human-input", name: "human" }));
      for (const h of opts.headsets) {
        const o = /** @type {HTMLOptionElement} */ (el("option", { value: h }, h));
        if (h === opts.human) o.selected = true;
        sel.append(o);
      }
      human = sel;
    } else {
      human = /** @type {HTMLInputElement} */ (el("input", { id: "login-human-input", name: "human", autocomplete: "username" }));
      human.value = opts.human;
    }
    humanBox.replaceChildren(human);
    tokenInput.required = opts.needToken;
    tokenInput.value = "";
    err.textContent = opts.error || "";
    form.hidden = false;
    return new Promise((resolve) => {
      const submit = (/** @type {SubmitEvent} */ e) => {
        e.preventDefault();
        const id = human.value.trim();
        if (!ID_PATTERN.test(id)) {
          err.textContent = "a human id: letters, digits and _ . ~ - only";
          return;
        }
        const token = tokenInput.value;
        tokenInput.value = "";
        form.hidden = true;
        form.removeEventListener("submit", submit);
        resolve({ human: id, token });
      };
      form.addEventListener("submit", submit);
    });
  }
}
