// HuggieBot face page: an SVG face driven by the face service's WebSocket.
// Messages (see protocol): hello, state (expression, notice), speech (mouth envelope), gaze.
"use strict";

(() => {
  // ---- Tunables -----------------------------------------------------------

  // Target face parameters per expression; the face eases between them.
  //   smile: mouth curve (-1 frown .. 1 big smile)   width: half mouth width
  //   lid: upper lids lowered (0 open .. 1 shut)     lower: lower lids raised (happy eyes)
  //   browUp: eyebrows raised (svg units)            browTilt: inner ends up (deg, worried)
  //   cheek: blush opacity
  const EXPRESSIONS = {
    idle:      { smile: 0.55, width: 46, lid: 0.06, lower: 0.08, browUp: 0,  browTilt: 0,  cheek: 0.25 },
    inviting:  { smile: 1.00, width: 58, lid: 0.00, lower: 0.12, browUp: 13, browTilt: -3, cheek: 0.55 },
    hugging:   { smile: 0.95, width: 54, lid: 0.12, lower: 0.62, browUp: 5,  browTilt: 4,  cheek: 0.90 },
    releasing: { smile: 0.40, width: 44, lid: 0.14, lower: 0.05, browUp: 4,  browTilt: 5,  cheek: 0.35 },
    fault:     { smile: -0.35, width: 36, lid: 0.10, lower: 0.00, browUp: 8, browTilt: 14, cheek: 0.00 },
  };
  const EXPRESSION_TAU = 0.22;   // s, easing of expression changes
  const GAZE_TAU = 0.14;         // s, easing of the pupils
  const MOUTH_ATTACK_TAU = 0.02; // s, mouth opening smoothing
  const MOUTH_RELEASE_TAU = 0.04;
  const PUPIL_X = 14, PUPIL_Y = 12;          // max pupil offset (svg units)
  const EYE_X = 85, BROW_Y = -88, MOUTH_Y = 62;
  const BLINK_MS = 170;
  const CAPTION_LINGER_MS = 900;
  const BACKOFF_MIN_MS = 500, BACKOFF_MAX_MS = 5000;

  // ---- Elements -----------------------------------------------------------

  const $ = (id) => document.getElementById(id);
  const face = $("face");
  const mouth = $("mouth");
  const mouthLine = $("mouth-line");
  const tongue = $("tongue");
  const lidsPath = $("lids-path");
  const lidLine = $("lid-line");
  const cheeks = $("cheeks");
  const browLeft = $("brow-left");
  const browRight = $("brow-right");
  const caption = $("caption");
  const notice = $("notice");
  const status = $("status");
  const pupils = Array.from(document.querySelectorAll(".pupil"));
  const lidLines = Array.from(document.querySelectorAll(".lid-line"));

  // ---- Helpers ------------------------------------------------------------

  const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));
  const lerp = (a, b, k) => a + (b - a) * k;
  const f2 = (v) => (Math.abs(v) < 0.005 ? 0 : v).toFixed(2);

  // Frame-rate independent exponential approach; snaps when close enough.
  function approach(current, goal, dt, tau, snap = 1e-3) {
    const next = goal + (current - goal) * Math.exp(-dt / tau);
    return Math.abs(next - goal) < snap ? goal : next;
  }

  // Set an attribute only when its text changes (keeps the DOM still when idle).
  function setAttr(el, name, value) {
    if (el.getAttribute(name) !== value) el.setAttribute(name, value);
  }

  // ---- Animated state -----------------------------------------------------

  let goal = EXPRESSIONS.idle;
  const shown = Object.assign({}, EXPRESSIONS.idle);
  const gaze = { x: 0, y: 0, goalX: 0, goalY: 0 };
  let speech = null;          // { start, frameS, env, duration }
  let open = 0;               // current mouth openness 0..1
  let speaking = false;
  let captionHideAt = 0;
  let blinkStart = -1;
  let nextBlink = performance.now() + 1500 + Math.random() * 2500;
  let last = performance.now();

  // ---- Message handlers ---------------------------------------------------

  function setExpression(name) {
    const known = Object.prototype.hasOwnProperty.call(EXPRESSIONS, name);
    const expression = known ? name : "idle";
    goal = EXPRESSIONS[expression];
    face.dataset.expression = expression;
  }

  // Words over the face for a state that waits for a person (the latched emergency stop).
  function setNotice(text) {
    const shown = typeof text === "string" ? text.trim() : "";
    if (notice.textContent !== shown) notice.textContent = shown;
    notice.hidden = shown === "";
  }

  function startSpeech(msg) {
    const env = Array.isArray(msg.envelope)
      ? msg.envelope.map((v) => clamp(Number(v) || 0, 0, 1))
      : [];
    const frameS = Number(msg.frame_s) > 0 ? Number(msg.frame_s) : 0.02;
    // Time 0 is the moment of receipt: playback starts when the message is sent.
    speech = { start: performance.now(), frameS, env, duration: env.length * frameS };
    mouth.dataset.speechId = String(msg.id ?? "");
    mouth.dataset.audible = String(msg.audible !== false);
    const text = typeof msg.text === "string" ? msg.text.trim() : "";
    caption.textContent = text;
    caption.classList.toggle("shown", text !== "");
    captionHideAt = 0;
  }

  function setGaze(msg) {
    const present = msg.present === true;
    gaze.goalX = present ? clamp(Number(msg.x) || 0, -1, 1) : 0;
    gaze.goalY = present ? clamp(Number(msg.y) || 0, -1, 1) : 0;
  }

  function handleMessage(data) {
    let msg;
    try {
      msg = JSON.parse(data);
    } catch (_) {
      return; // not JSON: ignore quietly
    }
    if (!msg || typeof msg !== "object") return;
    switch (msg.type) {
      case "hello":
        document.body.dataset.robot = String(msg.robot ?? "");
        break;
      case "state":
        face.dataset.state = String(msg.state ?? "unknown");
        setExpression(msg.expression);
        setNotice(msg.notice);
        break;
      case "speech":
        startSpeech(msg);
        break;
      case "gaze":
        setGaze(msg);
        break;
      default:
        break; // unknown kinds are ignored
    }
  }

  // ---- Per-frame updates --------------------------------------------------

  // Envelope value at t seconds (linear between frame centres).
  function envelopeAt(t) {
    const { env, frameS } = speech;
    const pos = clamp(t / frameS - 0.5, 0, env.length - 1);
    const i = Math.floor(pos);
    const j = Math.min(i + 1, env.length - 1);
    return lerp(env[i], env[j], pos - i);
  }

  function stepMouth(now, dt) {
    let active = false;
    let target = 0;
    if (speech) {
      const t = (now - speech.start) / 1000;
      if (t < speech.duration) {
        active = true;
        target = envelopeAt(Math.max(0, t));
      } else {
        speech = null;
        captionHideAt = now + CAPTION_LINGER_MS;
      }
    }
    const tau = target > open ? MOUTH_ATTACK_TAU : MOUTH_RELEASE_TAU;
    open = approach(open, target, dt, tau, active ? 0 : 0.004);
    if (!active && open < 0.004) open = 0; // exactly closed once speech is over
    speaking = active || open > 0;
    if (captionHideAt && now >= captionHideAt) {
      caption.classList.remove("shown");
      captionHideAt = 0;
    }
  }

  // Blink amount 0..1: occasional quick blinks, sometimes a double blink.
  function stepBlink(now) {
    if (blinkStart < 0 && now >= nextBlink) blinkStart = now;
    if (blinkStart < 0) return 0;
    const p = (now - blinkStart) / BLINK_MS;
    if (p >= 1) {
      blinkStart = -1;
      const double = Math.random() < 0.15;
      nextBlink = now + (double ? 90 : 2500 + Math.random() * 4000);
      return 0;
    }
    return p < 0.4 ? p / 0.4 : 1 - (p - 0.4) / 0.6; // close fast, open slower
  }

  function renderEyes(blink) {
    // Lids: the visible part of the eye is between the upper and lower lid curves.
    const lid = Math.max(shown.lid, blink);
    const bottomEnd = 44 - shown.lower * 36;
    const bottomCtrl = bottomEnd + 14 - shown.lower * 90;
    const topEnd = lerp(-46, bottomEnd, lid);
    const topCtrl = lerp(-62, bottomCtrl, lid);
    const n = (v) => v.toFixed(2);
    setAttr(lidsPath, "d",
      `M -50 ${n(topEnd)} Q 0 ${n(topCtrl)} 50 ${n(topEnd)} ` +
      `L 50 ${n(bottomEnd)} Q 0 ${n(bottomCtrl)} -50 ${n(bottomEnd)} Z`);
    setAttr(lidLine, "d", `M -50 ${n(topEnd)} Q 0 ${n(topCtrl)} 50 ${n(topEnd)}`);
    const lineOpacity = clamp((lid - 0.8) / 0.15, 0, 1).toFixed(2);
    for (const el of lidLines) setAttr(el, "opacity", lineOpacity);

    const pupil = `translate(${n(gaze.x * PUPIL_X)} ${n(gaze.y * PUPIL_Y)})`;
    for (const el of pupils) setAttr(el, "transform", pupil);
    setAttr(face, "data-gaze-x", f2(gaze.x));
    setAttr(face, "data-gaze-y", f2(gaze.y));

    // Eyebrows: raised, tilted (inner ends up = worried), dip a little on blinks.
    const y = n(BROW_Y - shown.browUp + blink * 3);
    setAttr(browLeft, "transform", `translate(${-EYE_X} ${y}) rotate(${n(-shown.browTilt)})`);
    setAttr(browRight, "transform", `translate(${EYE_X} ${y}) rotate(${n(shown.browTilt)})`);
    setAttr(cheeks, "opacity", shown.cheek.toFixed(3));
  }

  function renderMouth() {
    // Cubic upper and lower lip curves share the corners; the envelope drops the
    // lower one into a rounded open mouth (identical curves = exactly closed).
    const w = shown.width * (1 - 0.2 * open);
    const corner = MOUTH_Y - shown.smile * 12;
    const upper = MOUTH_Y + shown.smile * 11 - open * 3;
    const lower = upper + open * 62;
    const ux = w * 0.5;
    const lx = w * (0.5 + 0.4 * Math.min(1, open * 3));
    const n = (v) => v.toFixed(2);
    const d = `M ${n(-w)} ${n(corner)} C ${n(-ux)} ${n(upper)} ${n(ux)} ${n(upper)} ${n(w)} ${n(corner)} ` +
              `C ${n(lx)} ${n(lower)} ${n(-lx)} ${n(lower)} ${n(-w)} ${n(corner)} Z`;
    setAttr(mouth, "d", d);
    setAttr(mouthLine, "d", d);
    const bottom = corner + 0.75 * (lower - corner);
    setAttr(tongue, "cy", n(bottom + 2));
    setAttr(tongue, "rx", n(w * 0.5));
    setAttr(tongue, "ry", n(4 + open * 14));
    setAttr(mouth, "data-open", open.toFixed(3));
    setAttr(mouth, "data-speaking", speaking ? "true" : "false");
  }

  function frame() {
    const now = performance.now();
    const dt = clamp((now - last) / 1000, 0, 0.1);
    last = now;
    for (const key of Object.keys(shown)) {
      shown[key] = approach(shown[key], goal[key], dt, EXPRESSION_TAU);
    }
    gaze.x = approach(gaze.x, gaze.goalX, dt, GAZE_TAU);
    gaze.y = approach(gaze.y, gaze.goalY, dt, GAZE_TAU);
    stepMouth(now, dt);
    renderEyes(stepBlink(now));
    renderMouth();
  }

  function loop() {
    frame();
    requestAnimationFrame(loop);
  }

  // ---- Connection ---------------------------------------------------------

  let backoff = BACKOFF_MIN_MS;
  let everConnected = false;

  function setConnected(up) {
    document.body.dataset.connected = up ? "true" : "false";
    status.textContent = up ? "" : everConnected ? "disconnected — reconnecting…" : "connecting…";
  }

  function socketUrl() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    return `${scheme}//${location.host}/ws${location.search}`;
  }

  function scheduleReconnect() {
    setTimeout(connect, backoff);
    backoff = Math.min(backoff * 2, BACKOFF_MAX_MS);
  }

  function connect() {
    let sock;
    try {
      sock = new WebSocket(socketUrl());
    } catch (_) {
      scheduleReconnect(); // e.g. no host (opened from a file): keep trying quietly
      return;
    }
    sock.onopen = () => {
      backoff = BACKOFF_MIN_MS;
      everConnected = true;
      setConnected(true);
    };
    sock.onmessage = (ev) => handleMessage(ev.data);
    sock.onerror = () => {}; // a close event always follows; nothing to report
    sock.onclose = () => {
      setConnected(false);
      scheduleReconnect();
    };
  }

  // ---- Start --------------------------------------------------------------

  setConnected(false);
  frame();
  requestAnimationFrame(loop);
  // Fallback tick so the observable attributes stay current without rAF (hidden tab).
  setInterval(() => {
    if (performance.now() - last > 200) frame();
  }, 250);
  connect();
})();
