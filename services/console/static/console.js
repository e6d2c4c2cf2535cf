// HuggieBot operator console (Wizard-of-Oz): shows what the robot senses and does, and sends
// the operator's requests. Speaks the "Console" WebSocket protocol (see the service's docs):
// server → page: hello, state, user, chest, contact, gesture, decision, sent, reply, bus, arms;
// page → server: {"type":"request","action":A}, {"type":"arms","command":"estop"|"reset"}.
// Plain ES2020, no dependencies, no build step.
"use strict";

(() => {
  // ---------------------------------------------------------------- constants

  const IN_HUG = new Set(["hugging", "robot_gesture", "squeezing"]);
  const GESTURES = ["hold", "rub", "pat", "squeeze"];
  const WINDOW_S = 10;          // plotted history
  const FRAME_MS = 48;          // plots redraw at most ~20 fps
  const MAX_DECISIONS = 10;
  const MAX_LOG = 14;
  const BACKOFF_MIN_S = 0.5;
  const BACKOFF_MAX_S = 5;
  const STALE_S = 1.5;          // a stream silent this long is flagged in its plot
  const NO_ANSWER_S = 3;        // a request unanswered this long is flagged
  const CONFIRM_ARM_MS = 700;   // the reset's confirmation cannot be pressed sooner (a double click)
  const CONFIRM_OPEN_MS = 8000; // an unanswered confirmation closes by itself
  const ARMS_NAMES = { estop: "emergency stop", reset: "reset" };

  // ---------------------------------------------------------------- small helpers

  const $ = (sel) => document.querySelector(sel);

  /** A new element with a class and text. */
  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }

  const isNum = (v) => typeof v === "number" && Number.isFinite(v);
  const two = (n) => String(n).padStart(2, "0");

  /** "14:03:07" for a Date or unix seconds. */
  function clock(when) {
    const d = when instanceof Date ? when : new Date(when * 1000);
    return `${two(d.getHours())}:${two(d.getMinutes())}:${two(d.getSeconds())}`;
  }

  /** A number with a fixed count of decimals and thin-space thousands groups. */
  function fmt(v, decimals) {
    const s = Math.abs(v).toFixed(decimals);
    const [int, frac] = s.split(".");
    const grouped = int.length > 4 ? int.replace(/\B(?=(\d{3})+(?!\d))/g, "\u202f") : int;
    return (v < 0 && Number(s) !== 0 ? "−" : "") + grouped + (frac ? "." + frac : "");
  }

  /** "12 s", "3 min 05 s" */
  function duration(s) {
    s = Math.max(0, Math.floor(s));
    if (s < 60) return `${s} s`;
    if (s < 3600) return `${Math.floor(s / 60)} min ${two(s % 60)} s`;
    return `${Math.floor(s / 3600)} h ${two(Math.floor(s / 60) % 60)} min`;
  }

  const label = (action) => action.replace(/_/g, " ");

  /** Sets an element's text only when it changes (the frame loop calls this often). */
  function setText(node, text) {
    if (node.textContent !== text) node.textContent = text;
  }

  // ---------------------------------------------------------------- time series

  /** A ring buffer of (t, value) samples, times increasing. */
  class Series {
    constructor(capacity) {
      this.t = new Float64Array(capacity);
      this.v = new Float64Array(capacity);
      this.cap = capacity;
      this.start = 0;
      this.size = 0;
    }

    lastT() { return this.size ? this.t[(this.start + this.size - 1) % this.cap] : -Infinity; }
    lastV() { return this.size ? this.v[(this.start + this.size - 1) % this.cap] : NaN; }
    clear() { this.start = 0; this.size = 0; }

    /** Append a sample; repeats (a batch sent again on reconnect) are dropped, and a clock that
     *  jumps back by more than the window starts the series afresh. */
    push(t, v) {
      if (!isNum(t) || !isNum(v)) return;
      const last = this.lastT();
      if (t <= last) {
        if (t > last - WINDOW_S) return;
        this.clear();
      }
      const i = (this.start + this.size) % this.cap;
      this.t[i] = t;
      this.v[i] = v;
      if (this.size < this.cap) this.size++;
      else this.start = (this.start + 1) % this.cap;
    }

    /** Calls fn(t, v) for the samples from just before t0 on, oldest first. */
    each(t0, fn) {
      let k = 0;
      while (k < this.size - 1 && this.t[(this.start + k + 1) % this.cap] < t0) k++;
      for (; k < this.size; k++) {
        const i = (this.start + k) % this.cap;
        fn(this.t[i], this.v[i]);
      }
    }
  }

  /** The sender's clock as seen from here: offset = a low percentile of (arrival − stamp), so
   *  plots scroll smoothly with time, whatever the other host's clock says. */
  class SourceClock {
    constructor() { this.offset = null; }
    observe(t) {
      if (!isNum(t)) return;
      const d = Date.now() / 1000 - t;
      if (this.offset === null || d < this.offset) this.offset = d;
      else this.offset += (d - this.offset) * 0.02;
    }
    now() { return Date.now() / 1000 - (this.offset ?? 0); }
  }

  // ---------------------------------------------------------------- plots

  /** A "nice" step (1, 2, 2.5, 5 × 10^k) close to raw. */
  function niceStep(raw) {
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const f = raw / p;
    return p * (f <= 1 ? 1 : f <= 2 ? 2 : f <= 2.5 ? 2.5 : f <= 5 ? 5 : 10);
  }

  /** How many decimals show every multiple of step exactly (0.25 → 2, 50 → 0). */
  function decimalsOf(step) {
    for (let d = 0; d < 6; d++) {
      const k = step * Math.pow(10, d);
      if (Math.abs(k - Math.round(k)) < 1e-6 * k) return d;
    }
    return 6;
  }

  /** Colours come from the style sheet, so the theme lives in one place. */
  function cssColor(name) {
    return getComputedStyle(document.documentElement).getPropertyValue(name).trim() || "#888";
  }

  /**
   * One small time plot on a canvas: lines over the last WINDOW_S seconds, a y axis that
   * auto-scales to what is visible (or a fixed one), optional shaded intervals and markers.
   */
  class Plot {
    constructor(canvas, opts) {
      this.canvas = canvas;
      this.ctx = canvas.getContext("2d");
      this.lines = opts.lines;            // [{series, color}]
      this.clock = opts.clock;
      this.fixed = opts.fixed || null;    // [lo, hi, step] or null for auto
      this.includeZero = !!opts.includeZero;
      this.minSpan = opts.minSpan || 1;
      this.gapS = opts.gapS || 0.5;       // a longer silence breaks the line
      this.shade = opts.shade || null;    // () => [{from, to}] in the source's time
      this.markers = opts.markers || null; // () => [{t, text, color}]
      this.range = null;                  // the current auto range [lo, hi, step]
    }

    /** Match the backing store to the CSS size × devicePixelRatio; false when invisible. */
    fit() {
      const dpr = window.devicePixelRatio || 1;
      const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
      if (w < 10 || h < 10) return false;
      const bw = Math.round(w * dpr), bh = Math.round(h * dpr);
      if (this.canvas.width !== bw || this.canvas.height !== bh) {
        this.canvas.width = bw;
        this.canvas.height = bh;
      }
      this.ctx.setTransform(bw / w, 0, 0, bh / h, 0, 0);
      this.w = w;
      this.h = h;
      return true;
    }

    /** The y range: fixed, or the visible data's, kept while the data still fills it well
     *  (so the axis does not twitch with every sample). */
    yRange(t0, ticks) {
      if (this.fixed) return this.fixed;
      let lo = Infinity, hi = -Infinity;
      for (const line of this.lines) {
        line.series.each(t0, (t, v) => {
          if (t >= t0) { if (v < lo) lo = v; if (v > hi) hi = v; }
        });
      }
      if (lo > hi) return this.range || [0, 1, 0.25];
      if (this.includeZero) lo = Math.min(lo, 0);
      const r = this.range;
      if (r && r[3] === ticks && lo >= r[0] && hi <= r[1] && hi - lo >= 0.35 * (r[1] - r[0])) {
        return r;
      }
      if (hi - lo < this.minSpan) {
        const mid = (hi + lo) / 2;
        lo = mid - this.minSpan / 2;
        hi = mid + this.minSpan / 2;
        if (this.includeZero && lo < 0) { hi -= lo; lo = 0; }
      }
      const step = niceStep((hi - lo) / ticks);
      this.range = [Math.floor(lo / step) * step, Math.ceil(hi / step) * step, step, ticks];
      if (this.range[1] - this.range[0] < step) this.range[1] = this.range[0] + step;
      return this.range;
    }

    draw(colors) {
      if (!this.fit()) return;
      const { ctx, w, h } = this;
      const L = 58, R = 10, T = 8, B = 20;         // margins in CSS pixels
      const pw = w - L - R, ph = h - T - B;
      const now = this.clock.now(), t0 = now - WINDOW_S;
      const [lo, hi, step] = this.yRange(t0, ph > 150 ? 4 : ph > 80 ? 3 : 2);
      const x = (t) => L + ((t - t0) / WINDOW_S) * pw;
      const y = (v) => T + (1 - (v - lo) / (hi - lo)) * ph;

      ctx.clearRect(0, 0, w, h);
      ctx.font = "11px system-ui, sans-serif";
      ctx.lineWidth = 1;

      // shaded intervals (contact on)
      if (this.shade) {
        ctx.fillStyle = colors.contact;
        for (const iv of this.shade()) {
          const a = Math.max(x(iv.from), L), b = Math.min(x(iv.to ?? now), L + pw);
          if (b > a) ctx.fillRect(a, T, b - a, ph);
        }
      }

      // horizontal grid and y labels
      const decimals = decimalsOf(step);
      const labelEvery = Math.max(1, Math.ceil(16 / ((step / (hi - lo)) * ph)));
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      for (let n = 0, v = lo; v <= hi + step * 1e-6 && n < 40; n++, v = lo + n * step) {
        const yy = Math.round(y(v)) + 0.5;
        ctx.strokeStyle = colors.grid;
        ctx.beginPath(); ctx.moveTo(L, yy); ctx.lineTo(L + pw, yy); ctx.stroke();
        if (n % labelEvery) continue;
        ctx.fillStyle = colors.axis;
        ctx.fillText(fmt(v, decimals), L - 6, Math.min(Math.max(yy, T + 5), T + ph - 1));
      }

      // vertical grid and time labels: every 2 s (5 s when narrow), "now" at the right
      const every = pw > 320 ? 2 : 5;
      ctx.textBaseline = "top";
      for (let s = 0; s <= WINDOW_S; s += every) {
        const xx = Math.round(L + pw - (s / WINDOW_S) * pw) + 0.5;
        ctx.strokeStyle = colors.grid;
        ctx.beginPath(); ctx.moveTo(xx, T); ctx.lineTo(xx, T + ph); ctx.stroke();
        ctx.fillStyle = colors.axis;
        ctx.textAlign = s === 0 ? "right" : s === WINDOW_S ? "left" : "center";
        ctx.fillText(s === 0 ? "now" : `−${s} s`, xx, T + ph + 5);
      }

      // the lines, clipped to the plot area and broken at gaps
      ctx.save();
      ctx.beginPath(); ctx.rect(L, T, pw, ph); ctx.clip();
      ctx.lineJoin = "round";
      ctx.lineWidth = 1.6;
      let any = false;
      for (const line of this.lines) {
        ctx.strokeStyle = line.color;
        ctx.beginPath();
        let prev = -Infinity;
        line.series.each(t0, (t, v) => {
          if (t - prev > this.gapS) ctx.moveTo(x(t), y(v)); else ctx.lineTo(x(t), y(v));
          prev = t;
          any = true;
        });
        ctx.stroke();
      }

      // markers (decisions): a dashed line and its label
      if (this.markers) {
        ctx.setLineDash([3, 3]);
        ctx.lineWidth = 1;
        ctx.textAlign = "left";
        ctx.textBaseline = "top";
        ctx.font = "600 11px system-ui, sans-serif";
        const rowEnds = [];                   // right end of the last label in each row
        const marks = this.markers().sort((a, b) => a.t - b.t);
        for (const m of marks) {
          const xx = Math.round(x(m.t)) + 0.5;
          if (xx < L || xx > L + pw) continue;
          ctx.strokeStyle = m.color;
          ctx.beginPath(); ctx.moveTo(xx, T); ctx.lineTo(xx, T + ph); ctx.stroke();
          // the label goes into the first row where it does not overlap the one before
          const tw = ctx.measureText(m.text).width;
          const lx = Math.min(xx + 3, L + pw - tw - 2);
          let row = rowEnds.findIndex((end) => end < lx - 4);
          if (row < 0) row = Math.min(rowEnds.length, 2);
          rowEnds[row] = lx + tw;
          ctx.fillStyle = m.color;
          ctx.fillText(m.text, lx, T + 2 + row * 13);
        }
        ctx.setLineDash([]);
      }
      ctx.restore();

      // frame, and a note when there is nothing to draw
      ctx.strokeStyle = colors.grid;
      ctx.strokeRect(L + 0.5, T + 0.5, pw - 1, ph - 1);
      if (!any) {
        ctx.fillStyle = colors.axis;
        ctx.textAlign = "center";
        ctx.textBaseline = "middle";
        ctx.font = "12px system-ui, sans-serif";
        ctx.fillText("no data", L + pw / 2, T + ph / 2);
      }
    }
  }

  // ---------------------------------------------------------------- the page's model

  const data = {
    state: "unknown",
    stateT: null,
    pressure: new Series(1024),
    mic: new Series(1024),
    probs: Object.fromEntries(GESTURES.map((g) => [g, new Series(512)])),
    chestClock: new SourceClock(),
    gestureClock: new SourceClock(),
    chestAt: null,        // performance.now() of the last chest batch
    gestureAt: null,
    contact: [],          // [{from, to|null}] in the chest clock
    decisions: [],        // newest first, for the list and the plot markers
    pending: null,        // {action, seq|null, at, note}
    armsSeq: 0,           // the newest arms command shown (an older one's news is only logged)
    lastSentKey: null,    // the latest "sent"/"reply" shown, to skip a replay after reconnect
    lastReplyKey: null,
    fresh: { sent: false, reply: false }, // first of its kind on this connection?
    bad: 0,               // messages that could not be read
  };

  // ---------------------------------------------------------------- rendering: status

  function setBadge(id, level, text, title) {
    const b = document.getElementById(id);
    if (b.dataset.level !== level) b.dataset.level = level;
    setText(b, text);
    if (title !== undefined) b.title = title;
  }

  function onHello(m) {
    $("#robot").textContent = m.robot || "–";
    $("#operator").textContent = m.operator || "–";
    if (m.wizard_mode === true) {
      setBadge("wizard-mode", "ok", "wizard mode", "The behavior runs in wizard mode");
    } else if (m.wizard_mode === false) {
      setBadge("wizard-mode", "bad", "not in wizard mode",
        "The behavior service runs without --wizard: it will refuse requests");
    } else {
      setBadge("wizard-mode", "unknown", "wizard mode ?", "The behavior's mode is not known");
    }
  }

  function onBus(m) {
    if (m.behavior) {
      setBadge("bus", "ok", "behavior listening", "A behavior service listens to requests");
    } else {
      setBadge("bus", "warn", "no behavior listening",
        "No behavior service listens to requests: they will be refused");
    }
  }

  function onState(m) {
    const s = typeof m.state === "string" && m.state ? m.state : "unknown";
    data.state = s;
    data.stateT = isNum(m.t) ? m.t : null;
    $("#state").dataset.state = s;
    $("#state-name").textContent = label(s);
    $("#state-reason").textContent = m.reason || "–";
    document.title = `${label(s)} · HuggieBot console`;
    const stopped = s === "stopped";
    $("#estop-banner").hidden = !stopped;
    if (!stopped) closeResetConfirm();
    updateControls();
  }

  function onUser(m) {
    const present = !!m.present;
    const show = (id, v, text, unit) => {
      const dd = document.getElementById(id);
      if (!present || !isNum(v)) { dd.textContent = "–"; return; }
      dd.replaceChildren(document.createTextNode(text), el("small", "", unit));
    };
    show("user-distance", m.distance_m, fmt(m.distance_m, 2), "m");
    show("user-height", m.height_m, fmt(m.height_m, 2), "m");
    show("user-speed", m.speed_mps, (m.speed_mps > 0 ? "+" : "") + fmt(m.speed_mps, 2), "m/s");
    $("#user-present").dataset.on = String(present);
    $("#user-present").textContent = present ? "present" : "nobody";
    $("#user-approaching").dataset.on = String(present && !!m.approaching);
    $("#user-personal").dataset.on = String(present && !!m.in_personal_space);
    $("#user-track").textContent = present && isNum(m.track_id) && m.track_id >= 0
      ? `track ${m.track_id}` : "";
  }

  function onContact(m) {
    const on = !!m.on;
    const box = $("#contact");
    box.dataset.on = String(on);
    $("#contact-text").textContent = on ? "contact ON" : "contact off";
    // intervals for the plots' shading (a replayed event has the same t: ignore it)
    const t = isNum(m.t) ? m.t : data.chestClock.now();
    const last = data.contact[data.contact.length - 1];
    if (on && (!last || last.to !== null)) {
      if (!last || last.from !== t) data.contact.push({ from: t, to: null });
    } else if (!on && last && last.to === null) {
      last.to = Math.max(t, last.from);
    }
    const old = data.chestClock.now() - 2 * WINDOW_S;
    while (data.contact.length > 1 && data.contact[0].to !== null && data.contact[0].to < old) {
      data.contact.shift();
    }
  }

  // ---------------------------------------------------------------- rendering: streams

  function onChest(m) {
    const ts = Array.isArray(m.t) ? m.t : [];
    const ps = Array.isArray(m.pressure_pa) ? m.pressure_pa : [];
    const ms = Array.isArray(m.mic) ? m.mic : [];
    for (let i = 0; i < ts.length; i++) {
      data.pressure.push(ts[i], ps[i]);
      data.mic.push(ts[i], ms[i]);
    }
    if (ts.length) {
      data.chestClock.observe(ts[ts.length - 1]);
      data.chestAt = performance.now();
    }
    const p = data.pressure.lastV(), a = data.mic.lastV();
    $("#pressure-now").textContent = isNum(p) ? `${fmt(p, 1)} Pa` : "–";
    $("#mic-now").textContent = isNum(a) ? fmt(a, 0) : "–";
  }

  const legendValues = {};
  function buildLegend() {
    const box = $("#gesture-legend");
    for (const g of GESTURES) {
      const item = el("span", "legend-item");
      item.dataset.gesture = g;
      const sw = el("i");
      sw.style.background = `var(--g-${g})`;
      const val = el("b", "", "–");
      item.append(sw, document.createTextNode(g), val);
      box.append(item);
      legendValues[g] = { item, val };
    }
  }

  function onGesture(m) {
    const p = m.probabilities || {};
    const t = isNum(m.t) ? m.t : null;
    if (t === null) return;
    for (const g of GESTURES) data.probs[g].push(t, p[g]);
    data.gestureClock.observe(t);
    data.gestureAt = performance.now();
    for (const g of GESTURES) {
      const v = p[g];
      legendValues[g].val.textContent = isNum(v) ? v.toFixed(2) : "–";
      legendValues[g].item.classList.toggle("top", g === m.label);
    }
  }

  /** One gesture name, coloured. */
  function gestureSpan(g) {
    return el("span", `g g-${GESTURES.includes(g) ? g : "x"}`, g || "?");
  }

  function onDecision(m) {
    const key = `${m.index}|${m.t}`;
    if (data.decisions.some((d) => d.key === key)) return;   // replayed on reconnect
    data.decisions.unshift({ key, t: m.t, trigger: m.trigger, chosen: m.chosen, mode: m.mode });
    data.decisions.length = Math.min(data.decisions.length, MAX_DECISIONS);

    const li = el("li", "decision");
    li.dataset.index = String(m.index);
    const when = el("span", "time", isNum(m.t) ? clock(m.t) : "–");
    const what = el("span", "what");
    what.append(gestureSpan(m.trigger), el("span", "arrow", "→"), gestureSpan(m.chosen));
    const mode = el("span", `tag${m.mode === "wizard" ? " wizard" : ""}`, m.mode || "?");
    if (m.probabilities && typeof m.probabilities === "object") {
      li.title = `#${m.index}  ` + GESTURES
        .filter((g) => isNum(m.probabilities[g]))
        .map((g) => `${g} ${m.probabilities[g].toFixed(2)}`).join(" · ");
    }
    li.append(when, what, mode);
    const list = $("#decisions");
    list.prepend(li);
    while (list.children.length > MAX_DECISIONS) list.lastElementChild.remove();
    $("#decisions-empty").hidden = true;
  }

  // ---------------------------------------------------------------- rendering: answers

  /** Adds a line to the answers log (newest first). */
  function logAnswer(cls, text, tag) {
    const li = el("li", cls);
    const what = el("span", "what");
    if (tag) what.append(el("span", `tag ${tag.cls}`, tag.text));
    what.append(document.createTextNode(text));
    li.append(el("span", "time", clock(new Date())), what);
    const list = $("#answers");
    list.prepend(li);
    while (list.children.length > MAX_LOG) list.lastElementChild.remove();
  }

  function onSent(m) {
    const key = `${m.seq}|${m.action}`;
    const replay = data.fresh.sent && key === data.lastSentKey;
    data.fresh.sent = false;
    data.lastSentKey = key;
    if (replay) return;
    logAnswer("sent", `#${m.seq} ${m.action} on the bus`, { cls: "", text: "sent" });
    if (!data.pending || data.pending.seq === null || data.pending.action === m.action) {
      setPending({ action: m.action, seq: m.seq, at: performance.now() });
    }
  }

  /** The text for a reply, as the protocol has it ("rub refused: not in a hug (state idle)"). */
  function replyText(m) {
    if (m.accepted) return `${m.action} accepted${m.reason ? ": " + m.reason : ""}`;
    return `${m.action} refused${m.reason ? ": " + m.reason : ""}`;
  }

  function onReply(m) {
    const accepted = m.accepted === true;
    const text = replyText({ ...m, accepted });
    const key = `${m.seq}|${m.action}|${accepted}|${m.reason}`;
    const replay = data.fresh.reply && key === data.lastReplyKey;
    data.fresh.reply = false;
    data.lastReplyKey = key;

    const r = $("#last-reply");
    r.textContent = text;
    r.classList.remove("empty");
    r.dataset.accepted = String(accepted);
    r.dataset.action = String(m.action);
    r.dataset.seq = String(m.seq);
    $("#last-reply-meta").textContent = `request #${m.seq} · ${clock(new Date())}`;
    if (replay) return;

    const box = r.parentElement;
    box.classList.remove("fresh");
    void box.offsetWidth;                 // restart the highlight animation
    box.classList.add("fresh");
    logAnswer(accepted ? "accepted" : "refused", text,
      accepted ? { cls: "ok", text: "ok" } : { cls: "no", text: "no" });
    if (data.pending && (data.pending.seq === m.seq || data.pending.seq === null)) setPending(null);
  }

  /** The request waiting for its answer, shown under the last reply. */
  function setPending(p) {
    data.pending = p;
    const box = $("#pending");
    box.hidden = !p;
    box.classList.remove("warn");
    if (p) box.textContent = p.note || (p.seq === null
      ? `${p.action}: sending…` : `${p.action} #${p.seq}: waiting for the behavior…`);
  }

  /** Flags a request that has had no answer for a while. */
  function checkPending() {
    const p = data.pending;
    if (!p || p.note) return;
    const waited = (performance.now() - p.at) / 1000;
    const box = $("#pending");
    if (waited > NO_ANSWER_S && !box.classList.contains("warn")) {
      box.classList.add("warn");
      box.textContent = p.seq === null
        ? `${p.action}: not confirmed by the console server after ${NO_ANSWER_S} s`
        : `${p.action} #${p.seq}: no answer after ${NO_ANSWER_S} s`;
    }
  }

  // ---------------------------------------------------------------- controls

  /** The squeeze toggle follows the state; gesture buttons look dormant outside a hug. */
  function updateControls() {
    const squeezing = data.state === "squeezing";
    const toggle = $("#squeeze-toggle");
    toggle.dataset.action = squeezing ? "squeeze_stop" : "squeeze_start";
    toggle.querySelector(".act-label").textContent = squeezing ? "Squeeze stop" : "Squeeze start";
    const inHug = IN_HUG.has(data.state);
    for (const b of document.querySelectorAll("button.act:not(.release)")) {
      b.classList.toggle("dim", !inHug);
    }
    const hint = $("#hug-hint");
    if (data.state === "stopped") {
      hint.textContent = "Emergency stop: the arms take nothing until an operator resets them.";
      hint.className = "hint warn";
    } else if (data.state === "unknown") {
      hint.textContent = "No behavior state heard yet.";
      hint.className = "hint warn";
    } else if (!inHug) {
      hint.textContent = `Not in a hug (${label(data.state)}): gestures will likely be refused.`;
      hint.className = "hint";
    } else {
      hint.textContent = "In a hug: gestures can be carried out.";
      hint.className = "hint";
    }
  }

  /** Sends one request; the server's "sent" and the behavior's "reply" follow. */
  function request(action) {
    const btn = document.querySelector(`button[data-action="${action}"]`);
    if (btn) {
      btn.classList.remove("flash");
      void btn.offsetWidth;
      btn.classList.add("flash");
      setTimeout(() => btn.classList.remove("flash"), 160);
    }
    if (!ws || ws.readyState !== WebSocket.OPEN) {
      const note = `${action} not sent: not connected`;
      logAnswer("local", note, { cls: "no", text: "–" });
      setPending({ action, seq: null, at: performance.now(), note });
      $("#pending").classList.add("warn");
      return;
    }
    ws.send(JSON.stringify({ type: "request", action }));
    setPending({ action, seq: null, at: performance.now() });
  }

  // ---------------------------------------------------------------- the arms: stop, reset

  /** Shows the last emergency stop or reset and the arms' answer; data-* say which. */
  function showArms(id, command, event, text, final) {
    const box = $("#arms-answer");
    box.hidden = false;
    box.dataset.id = id;
    box.dataset.command = command;
    box.dataset.event = event;
    box.dataset.final = String(final);
    box.replaceChildren(el("span", "time", clock(new Date())), el("span", "what", text));
  }

  function onArms(m) {
    const command = ARMS_NAMES[m.command] ? m.command : "?";
    const event = typeof m.event === "string" ? m.event : "?";
    const id = typeof m.id === "string" ? m.id : "";
    const text = typeof m.text === "string" ? m.text : `${command}: ${event}`;
    const seq = isNum(m.seq) ? m.seq : 0;
    if (seq >= data.armsSeq) {
      data.armsSeq = seq;
      showArms(id, command, event, text, m.final === true);
    }
    // accepted, released: steps on the way, the outcome follows at once; the log keeps that
    if (m.final !== true && event !== "sent" && event !== "unanswered") return;
    const cls = event === "refused" || event === "unanswered" ? "refused"
      : event === "sent" ? "sent" : "accepted";
    const tag = event === "refused" ? { cls: "no", text: "no" }
      : event === "unanswered" ? { cls: "no", text: "?" }
      : event === "sent" ? { cls: "", text: "sent" } : { cls: "ok", text: "arms" };
    logAnswer(cls, text, tag);
  }

  /** An emergency stop or a reset to the arms; the server's "arms" messages follow. */
  function sendArms(command) {
    if (!ws || ws.readyState !== WebSocket.OPEN) {
      const note = `${ARMS_NAMES[command]} not sent: not connected to the console server`;
      showArms("", command, "local", note, true);
      logAnswer("local", note, { cls: "no", text: "–" });
      return;
    }
    ws.send(JSON.stringify({ type: "arms", command }));
    showArms("", command, "sending", `${ARMS_NAMES[command]}: sending…`, false);
  }

  let confirmArm = null;
  let confirmClose = null;

  /** The reset is two acts: Reset… opens a confirmation, whose button wakes after a moment. */
  function openResetConfirm() {
    if (!$("#reset-confirm").hidden) return;
    $("#arms-reset").hidden = true;
    $("#reset-confirm").hidden = false;
    const yes = $("#arms-reset-confirm");
    yes.disabled = true;
    confirmArm = setTimeout(() => { yes.disabled = false; }, CONFIRM_ARM_MS);
    confirmClose = setTimeout(closeResetConfirm, CONFIRM_OPEN_MS);
  }

  function closeResetConfirm() {
    clearTimeout(confirmArm);
    clearTimeout(confirmClose);
    confirmArm = confirmClose = null;
    $("#arms-reset-confirm").disabled = true;
    $("#reset-confirm").hidden = true;
    $("#arms-reset").hidden = false;
  }

  function setupArms() {
    const press = (id, fn) => $(id).addEventListener("click", (e) => {
      fn();
      if (e.detail > 0) e.currentTarget.blur();   // as the other buttons: no focus left behind
    });
    press("#arms-estop", () => sendArms("estop"));
    press("#arms-reset", openResetConfirm);
    press("#arms-reset-cancel", closeResetConfirm);
    press("#arms-reset-confirm", () => {
      if ($("#arms-reset-confirm").disabled) return;
      closeResetConfirm();
      sendArms("reset");
    });
  }

  function setupControls() {
    for (const b of document.querySelectorAll("button[data-action]")) {
      b.addEventListener("click", (e) => {
        request(b.dataset.action);
        // a mouse click leaves no focus behind, so Space means release and not "click again"
        if (e.detail > 0) b.blur();
      });
    }
    document.addEventListener("keydown", onKey);
    // Space activates a focused button on key-up: never let it click anything else
    document.addEventListener("keyup", (e) => {
      if (e.key === " " || e.code === "Space") e.preventDefault();
    });
  }

  /** r rub, p pat, s squeeze, S squeeze start/stop, x / Space / Escape release. */
  function actionForKey(e) {
    const k = e.key;
    if (k === "x" || k === "X" || k === " " || k === "Spacebar" || k === "Escape") return "release";
    if (k === "S" || (k === "s" && e.shiftKey)) {
      return data.state === "squeezing" ? "squeeze_stop" : "squeeze_start";
    }
    if (k === "s") return "squeeze";
    if (k === "r" || k === "R") return "rub";
    if (k === "p" || k === "P") return "pat";
    return null;
  }

  function onKey(e) {
    if (e.ctrlKey || e.metaKey || e.altKey || e.isComposing) return;   // browser shortcuts
    const t = e.target;
    if (t && (t.isContentEditable || /^(INPUT|TEXTAREA|SELECT)$/.test(t.tagName))) return;
    const action = actionForKey(e);
    if (!action) return;
    e.preventDefault();
    if (e.repeat) return;                 // holding a key sends once
    request(action);
  }

  // ---------------------------------------------------------------- connection

  let ws = null;
  let backoff = BACKOFF_MIN_S;
  let retryTimer = null;
  let retryAt = 0;

  function wsUrl() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    return `${scheme}//${location.host}/ws${location.search}`;
  }

  function setConnected(on) {
    document.body.dataset.connected = on ? "true" : "false";
    if (on) setBadge("conn", "ok", "connected");
    $("#banner").hidden = on;
  }

  /** Updates the "reconnecting in …" texts while waiting. */
  function showRetry() {
    if (ws && ws.readyState === WebSocket.CONNECTING) {
      setBadge("conn", "bad", "connecting…");
      return;
    }
    const left = Math.max(0, (retryAt - performance.now()) / 1000);
    setBadge("conn", "bad", "disconnected");
    setText($("#banner"),
      `Disconnected from the console server — reconnecting in ${left.toFixed(1)} s. ` +
      "What you see is the last known state; requests cannot be sent.");
  }

  function connect() {
    retryTimer = null;
    let sock;
    try {
      sock = new WebSocket(wsUrl());
    } catch (_) {
      scheduleReconnect();
      return;
    }
    ws = sock;
    setBadge("conn", document.body.dataset.connected === "true" ? "ok" : "bad", "connecting…");
    sock.addEventListener("open", () => {
      if (ws !== sock) return;
      backoff = BACKOFF_MIN_S;
      data.fresh.sent = data.fresh.reply = true;
      if (data.pending && data.pending.note) setPending(null);   // "not sent" is history now
      setConnected(true);
    });
    sock.addEventListener("message", (e) => { if (ws === sock) onMessage(e.data); });
    sock.addEventListener("close", () => {
      if (ws !== sock) return;
      ws = null;
      setConnected(false);
      scheduleReconnect();
    });
    // "error" is always followed by "close", which does the work
  }

  function scheduleReconnect() {
    if (retryTimer !== null) return;
    const delay = backoff;
    backoff = Math.min(backoff * 2, BACKOFF_MAX_S);
    retryAt = performance.now() + delay * 1000;
    retryTimer = setTimeout(connect, delay * 1000);
    showRetry();
  }

  const handlers = {
    hello: onHello,
    state: onState,
    user: onUser,
    chest: onChest,
    contact: onContact,
    gesture: onGesture,
    decision: onDecision,
    sent: onSent,
    reply: onReply,
    bus: onBus,
    arms: onArms,
  };

  function onMessage(text) {
    let m;
    try {
      m = JSON.parse(text);
    } catch (_) {
      countBad();
      return;
    }
    const handler = m && typeof m === "object" ? handlers[m.type] : undefined;
    if (!handler) return;                 // a kind this page does not know: ignore
    try {
      handler(m);
    } catch (_) {
      countBad();                         // a malformed message must not stop the page
    }
  }

  function countBad() {
    data.bad++;
    $("#conn").title = `${data.bad} message(s) could not be read`;
  }

  // ---------------------------------------------------------------- animation loop

  let plots = [];
  let colors = null;
  let staleNodes = [];
  let lastFrame = 0;

  function setupPlots() {
    colors = {
      grid: cssColor("--plot-grid"),
      axis: cssColor("--plot-axis"),
      contact: cssColor("--plot-contact"),
      gesture: Object.fromEntries(GESTURES.map((g) => [g, cssColor(`--g-${g}`)])),
    };
    staleNodes = ["chest", "gesture"].map((kind) => [
      kind, [...document.querySelectorAll(`[data-stale-for="${kind}"]`)],
    ]);
    const contact = () => data.contact;
    plots = [
      new Plot($("#plot-pressure"), {
        lines: [{ series: data.pressure, color: cssColor("--plot-pressure") }],
        clock: data.chestClock, minSpan: 20, shade: contact,
      }),
      new Plot($("#plot-mic"), {
        lines: [{ series: data.mic, color: cssColor("--plot-mic") }],
        clock: data.chestClock, minSpan: 50, includeZero: true, shade: contact,
      }),
      new Plot($("#plot-gesture"), {
        lines: GESTURES.map((g) => ({ series: data.probs[g], color: colors.gesture[g] })),
        clock: data.gestureClock, fixed: [0, 1, 0.2], gapS: 2,
        markers: () => data.decisions.filter((d) => isNum(d.t)).map((d) => ({
          t: d.t, text: d.chosen, color: colors.gesture[d.chosen] || colors.axis,
        })),
      }),
    ];
  }

  /** "no data for 3 s" next to a plot whose stream went quiet. */
  function staleNotes() {
    const now = performance.now();
    for (const [kind, notes] of staleNodes) {
      const at = kind === "chest" ? data.chestAt : data.gestureAt;
      const quiet = at === null ? 0 : (now - at) / 1000;
      for (const note of notes) {
        note.hidden = !(quiet > STALE_S);
        if (quiet > STALE_S) setText(note, `no data for ${duration(quiet)}`);
      }
    }
  }

  function frame(ts) {
    requestAnimationFrame(frame);
    if (ts - lastFrame < FRAME_MS) return;
    lastFrame = ts;
    for (const p of plots) p.draw(colors);
    staleNotes();
    checkPending();
    if (ws === null) showRetry();
    setText($("#state-since"), data.stateT !== null
      ? `since ${clock(data.stateT)} · ${duration(Date.now() / 1000 - data.stateT)}` : "");
  }

  // ---------------------------------------------------------------- start

  function start() {
    buildLegend();
    setupPlots();
    setupControls();
    setupArms();
    updateControls();
    setConnected(false);
    setBadge("conn", "unknown", "connecting…");
    $("#banner").hidden = true;          // no alarm before the first attempt has failed
    connect();
    requestAnimationFrame(frame);
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
