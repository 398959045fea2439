// A quadprobe session in the participant's browser: the page's checks, the participant's
// geometry (card and blind spot), the instructions, the trials (blank, the stimulus with its
// blinking probe, the gauge), pauses, and every trial sent to the server as it ends, kept in
// the browser's storage until the server confirms it. The engine computed the stimuli (the
// study file) and keeps the schedule and the truths (the server); the page draws, times and
// reports the participant's input.
"use strict";

(function () {
  const K = window.QuadprobeKernel;
  const page = document.getElementById("page");
  const stage = document.getElementById("stage");
  const marks = document.getElementById("marks");
  // what the tests (and a curious participant) can read of the page's state
  const state = (window.quadprobeState = { step: "loading", sent: 0, problems: [] });
  let transport = null; // where the trials go (serveTransport or jatosTransport)

  function say(text) {
    page.style.display = "flex";
    page.textContent = text;
  }
  function hide() {
    page.style.display = "none";
  }
  const grey = (c) => "rgb(" + c + "," + c + "," + c + ")";

  function nextKey(keys) {
    return new Promise((resolve) => {
      function onKey(ev) {
        if (keys.includes(ev.code) || keys.includes(ev.key)) {
          window.removeEventListener("keydown", onKey);
          ev.preventDefault();
          resolve(ev);
        }
      }
      window.addEventListener("keydown", onKey);
    });
  }
  const frame = () => new Promise((resolve) => requestAnimationFrame(resolve));

  // -- where the trials go: quadprobe serve, or JATOS through jatos.js ------------------------
  // A transport gives the session (its schedule and the next trial), sends one trial ("stored":
  // the server holds it; "again": not confirmed, to be sent again), reports what the page
  // measured of itself, and ends the session.
  function serveTransport() {
    const token = location.pathname.split("/")[2];
    const api = (what) => "/api/" + token + "/" + what;
    async function post(what, body) {
      const r = await fetch(api(what), {
        method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
      });
      return { status: r.status, body: await r.json().catch(() => ({})) };
    }
    return {
      storeKey: "quadprobe:" + token,
      problem: () => null,
      session: async () => (await fetch(api("session"))).json(),
      async sendTrial(trial) {
        const answer = await post("trial", trial).catch(() => null);
        if (answer && answer.status === 200) return "stored";
        // a 409 whose next trial is past this one: on disk already (its answer was lost)
        if (answer && answer.status === 409 && answer.body.next > trial.trial_index) return "stored";
        return "again";
      },
      report: (body) => post("report", body).catch(() => null),
      finish: async () => null,
    };
  }
  // In JATOS the study file carries each participant's schedule; the study link names the
  // participant (?participant=ID); each trial is a line appended to the component's result
  // data, and the next trial is kept in the study session data once JATOS confirms a line.
  function jatosTransport(study) {
    const j = study.jatos, jt = window.jatos;
    const participant = String((jt.urlQueryParameters || {}).participant || "");
    const load = Math.random().toString(36).slice(2) + Date.now().toString(36);
    let seq = 0, next = 0;
    const line = (kind, body) => JSON.stringify(Object.assign({
      [j.line_mark]: kind, format: j.line_format, experiment: study.experiment,
      config_sha256: j.config_sha256, participant, session: j.session, load, seq: seq++,
    }, body)) + "\n";
    const append = (text) => new Promise((resolve) => {
      try {
        jt.appendResultData(text).then(() => resolve(true), () => resolve(false));
      } catch (e) {
        resolve(false);
      }
    });
    const ids = () => ({ study_result_id: jt.studyResultId || null,
      component_result_id: jt.componentResultId || null, worker_id: jt.workerId || null,
      worker_type: jt.workerType || null, jatos_version: jt.version || null });
    return {
      storeKey: "quadprobe:jatos:" + study.experiment + ":" + participant + ":" + j.session,
      problem() {
        if (!participant) return "this study link names no participant (it needs ?participant=ID)";
        if (!j.schedules[participant]) return "participant " + participant + " is not in this study";
        return null;
      },
      async session() {
        const kept = (jt.studySessionData || {})[j.line_mark];
        if (kept && kept.participant === participant && kept.session === j.session) next = kept.next;
        return { participant, session: j.session, next, trials: j.schedules[participant] };
      },
      async sendTrial(trial) {
        if (!(await append(line("trial", { trial })))) return "again";
        next = Math.max(next, trial.trial_index + 1);
        const kept = {};
        kept[j.line_mark] = { participant, session: j.session, next, experiment: study.experiment };
        // not waited for: the next trial's confirmation sets it again if this one fails
        Promise.resolve(jt.setStudySessionData(kept)).catch(() => null);
        return "stored";
      },
      report: (body) => append(line("report", { report: body, jatos: ids() })),
      async finish() {
        const end = jt.endStudyAjax || jt.endStudyWithoutRedirect;
        if (end) await Promise.resolve(end.call(jt, true)).catch(() => null);
      },
    };
  }

  // -- sending, kept until confirmed --------------------------------------------------------
  function unsent() {
    try {
      return JSON.parse(localStorage.getItem(transport.storeKey) || "[]");
    } catch (e) {
      return [];
    }
  }
  // the trial after the last one the server confirmed: a reload resumes there even if the
  // server's own record of it (JATOS's study session data) was not updated
  function confirmedNext() {
    return Number(localStorage.getItem(transport.storeKey + ":next") || 0);
  }
  function keep(list) {
    localStorage.setItem(transport.storeKey, JSON.stringify(list));
  }
  let sending = null;
  // Send every kept trial in order; a failed send is tried again after a back-off (0.5 s,
  // doubling, at most 30 s) and never given up.
  function flush() {
    if (sending) return sending;
    const run = async () => {
      await Promise.resolve(); // "sending" is set before this runs on
      let wait = 500;
      for (;;) {
        const list = unsent();
        if (list.length === 0) break;
        const head = list[0];
        if ((await transport.sendTrial(head)) === "stored") {
          keep(unsent().filter((t) => t.trial_index !== head.trial_index));
          localStorage.setItem(transport.storeKey + ":next",
            String(Math.max(confirmedNext(), head.trial_index + 1)));
          state.sent += 1;
          wait = 500;
          continue;
        }
        state.retries = (state.retries || 0) + 1;
        await new Promise((r) => setTimeout(r, wait));
        wait = Math.min(30000, wait * 2);
      }
    };
    sending = run().finally(() => {
      sending = null;
    });
    return sending;
  }
  function send(trial) {
    keep(unsent().concat([trial]));
    flush();
  }

  // -- drawing --------------------------------------------------------------------------------
  let gl = null;
  const programs = {};
  let lut = null; // the display's LUT texture: texel i holds entries i and i + 1
  function lutTexture(study) {
    if (lut) return lut;
    const n = study.lut.length;
    const pairs = new Float32Array(n * 2);
    for (let i = 0; i < n; i++) {
      pairs[2 * i] = study.lut[i];
      pairs[2 * i + 1] = study.lut[Math.min(i + 1, n - 1)];
    }
    lut = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, lut);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RG32F, n, 1, 0, gl.RG, gl.FLOAT, pairs);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    return lut;
  }
  function sceneProgram(study, id, scale, width, height) {
    let p = programs[id];
    if (!p) {
      const s = study.scenes[id];
      p = K.program(gl, study.vertex, s.display);
      K.setUniforms(gl, p, s.uniforms);
      K.setUniforms(gl, p, [{ name: "u_lut", type: "sampler2D", count: 1, values: [0] },
        { name: "u_lut_size", type: "int", count: 1, values: [study.lut.length] }]);
      programs[id] = p = { prog: p, tex: lutTexture(study) };
    }
    K.setScale(gl, p.prog, scale, width, height);
    return p;
  }
  function drawScene(study, id, geo) {
    const p = sceneProgram(study, id, geo.scale, stage.width, stage.height);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, stage.width, stage.height);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, p.tex);
    gl.useProgram(p.prog);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }
  function clearStage(code) {
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.clearColor(code / 255, code / 255, code / 255, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
  }
  function clearMarks() {
    marks.getContext("2d").clearRect(0, 0, marks.width, marks.height);
  }
  function drawProbe(study, xy, geo) {
    const c = marks.getContext("2d");
    const p = study.trial.probe, m = study.marks, s = geo.scale;
    const x = xy[0] * s, y = xy[1] * s;
    c.beginPath();
    c.arc(x, y, (p.radius_px + p.outline_px) * s, 0, 2 * Math.PI);
    c.fillStyle = grey(m.probe_outline_code);
    c.fill();
    c.beginPath();
    c.arc(x, y, p.radius_px * s, 0, 2 * Math.PI);
    c.fillStyle = grey(m.probe_code);
    c.fill();
  }

  // -- the gauge: its setting as the lab's (quadprobe.session.gauge), drawn where it is -------
  const DRAG_PX_PER_UNIT = 200, MAX_SLANT_DEG = 89, TILT_STEP = [2, 0.25], SLANT_STEP = [1, 0.1];
  const rad = (d) => (d * Math.PI) / 180, deg = (r) => (r * 180) / Math.PI;
  function setting(slant, tilt) {
    return [Math.min(Math.max(slant, 0), MAX_SLANT_DEG), ((tilt % 360) + 360) % 360];
  }
  function fromDisc(qx, qy) {
    let r = Math.hypot(qx, qy);
    const limit = Math.sin(rad(MAX_SLANT_DEG));
    if (r > limit) { qx = (qx * limit) / r; qy = (qy * limit) / r; r = limit; }
    return setting(deg(Math.asin(r)), r > 0 ? deg(Math.atan2(qy, qx)) : 0);
  }
  function drag(st, dx, dy) {
    const s = Math.sin(rad(st[0]));
    return fromDisc(s * Math.cos(rad(st[1])) + dx / DRAG_PX_PER_UNIT,
      s * Math.sin(rad(st[1])) - dy / DRAG_PX_PER_UNIT);
  }
  function key(st, name, fine) {
    const k = fine ? 1 : 0;
    if (name === "left") return setting(st[0], st[1] + TILT_STEP[k]);
    if (name === "right") return setting(st[0], st[1] - TILT_STEP[k]);
    if (name === "up") return setting(st[0] + SLANT_STEP[k], st[1]);
    return setting(st[0] - SLANT_STEP[k], st[1]);
  }
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const scaleV = (a, k) => [a[0] * k, a[1] * k, a[2] * k];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const norm = (a) => Math.hypot(a[0], a[1], a[2]);
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
    a[0] * b[1] - a[1] * b[0]];
  // the normal a view-convention slant and tilt mean at an eye point (orientation.py)
  function normalAt(st, x) {
    const s = rad(st[0]), t = rad(st[1]);
    const e = scaleV(x, -1 / norm(x));
    let a = [1 - e[0] * e[0], -e[0] * e[1], -e[0] * e[2]];
    a = scaleV(a, 1 / norm(a));
    const b = cross(e, a);
    const img = (m) => [m[0] * x[2] - x[0] * m[2], m[1] * x[2] - x[1] * m[2]];
    const [ax, ay] = img(a), [bx, by] = img(b);
    const det = ax * by - ay * bx;
    const alpha = (Math.cos(t) * by - Math.sin(t) * bx) / det;
    const beta = (ax * Math.sin(t) - ay * Math.cos(t)) / det;
    let m = add(scaleV(a, alpha), scaleV(b, beta));
    m = scaleV(m, 1 / norm(m));
    return add(scaleV(e, Math.cos(s)), scaleV(m, Math.sin(s)));
  }
  // the gauge's circle and stick projected with the design's camera (normal_outline)
  function outline(study, n, x) {
    const d = study.design, g = study.trial.gauge;
    const r3 = (g.radius_px * x[2]) / d.z_p;
    const helper = Math.abs(n[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    let a = cross(n, helper);
    a = scaleV(a, 1 / norm(a));
    const b = cross(n, a);
    const project = (p) => [d.axis[0] + (p[0] * d.z_p) / p[2], d.axis[1] - (p[1] * d.z_p) / p[2]];
    const circle = [];
    for (let k = 0; k < 64; k++) {
      const phi = (2 * Math.PI * k) / 64;
      circle.push(project(add(x, scaleV(add(scaleV(a, Math.cos(phi)), scaleV(b, Math.sin(phi))), r3))));
    }
    return { circle, stick: [project(x), project(add(x, scaleV(n, g.stick_length * r3)))] };
  }
  function drawGauge(study, trial, st, geo) {
    clearMarks();
    const c = marks.getContext("2d"), g = study.trial.gauge, m = study.marks, s = geo.scale;
    const o = outline(study, normalAt(st, trial.probe_point), trial.probe_point);
    const path = () => {
      c.beginPath();
      o.circle.forEach((p, k) => (k ? c.lineTo(p[0] * s, p[1] * s) : c.moveTo(p[0] * s, p[1] * s)));
      c.closePath();
      c.moveTo(o.stick[0][0] * s, o.stick[0][1] * s);
      c.lineTo(o.stick[1][0] * s, o.stick[1][1] * s);
    };
    c.lineJoin = "round";
    path();
    c.strokeStyle = grey(m.gauge_outline_code);
    c.lineWidth = (g.line_width_px + 2 * g.outline_px) * s;
    c.stroke();
    path();
    c.strokeStyle = grey(m.gauge_code);
    c.lineWidth = g.line_width_px * s;
    c.stroke();
  }

  // -- a trial ----------------------------------------------------------------------------------
  let epoch = null; // the session clock's zero: the first frame's time (ms)
  const clock = (t) => (t - epoch) / 1000;
  // the frames of a trial: each rAF time kept, a frame later than 1.5 refreshes counted dropped
  function frameClock(geo) {
    const frames = [];
    let last = null, dropped = 0;
    const period = 1000 / geo.refreshHz;
    return {
      frames,
      dropped: () => dropped,
      async tick() {
        const t = await frame();
        if (last !== null && t - last > 1.5 * period) dropped += 1;
        frames.push(+(t - epoch).toFixed(3));
        last = t;
        return t;
      },
    };
  }
  // the blank, then the stimulus with its marks blinking (`draw(k)`: the k-th half-cycle's
  // marks); return the stimulus onset (ms)
  async function present(study, trial, geo, fc, draw) {
    clearMarks();
    clearStage(study.scenes[trial.scene_id].background_code);
    const blankEnd = performance.now() + study.trial.blank_s * 1000;
    while ((await fc.tick()) < blankEnd);
    drawScene(study, trial.scene_id, geo);
    const p = study.trial.probe;
    let onset = null;
    for (;;) {
      const t = await fc.tick();
      if (onset === null) onset = t;
      const since = (t - onset) / 1000;
      if (since >= p.duration_s) break;
      clearMarks();
      draw(Math.floor(since * p.blink_hz * 2));
    }
    return onset;
  }
  function report(trial, events, onset, shown, response, fc, geo) {
    return {
      trial_index: trial.index, probe_id: trial.probe_id, events,
      stimulus_onset_s: clock(onset), response_shown_s: clock(shown), response_s: clock(response),
      frames_dropped: fc.dropped(), frames: { times_ms: fc.frames, refresh_hz: geo.refreshHz },
    };
  }

  // the gauge task: the dot blinking, then the gauge (drags and arrow keys until Space or Enter)
  async function gaugeTrial(study, trial, geo) {
    const fc = frameClock(geo);
    const onset = await present(study, trial, geo, fc, (k) => {
      if (k % 2 === 0) drawProbe(study, trial.probe_xy, geo);
    });
    let st = setting(trial.initial[0], trial.initial[1]);
    const events = [];
    let shown = null, response = null, dragging = false;
    const toDesign = (css) => (css * window.devicePixelRatio) / geo.scale;
    const down = () => { dragging = true; };
    const up = () => { dragging = false; };
    const move = (ev) => {
      if (!dragging || (ev.movementX === 0 && ev.movementY === 0)) return;
      const dx = toDesign(ev.movementX), dy = toDesign(ev.movementY);
      events.push(["drag", dx, dy]);
      st = drag(st, dx, dy);
    };
    const keydown = (ev) => {
      const name = { ArrowLeft: "left", ArrowRight: "right", ArrowUp: "up", ArrowDown: "down" }[ev.key];
      if (response !== null) return;
      if (name) {
        events.push(["key", name, ev.shiftKey]);
        st = key(st, name, ev.shiftKey);
        ev.preventDefault();
      } else if (ev.key === " " || ev.key === "Enter") {
        events.push(["key", ev.key === " " ? "space" : "enter", false]);
        response = ev.timeStamp;
        ev.preventDefault();
      }
    };
    window.addEventListener("pointerdown", down);
    window.addEventListener("pointerup", up);
    window.addEventListener("pointermove", move);
    window.addEventListener("keydown", keydown);
    state.step = "gauge";
    state.trial = trial.index;
    while (response === null) {
      drawGauge(study, trial, st, geo);
      const t = await fc.tick();
      if (shown === null) shown = t;
    }
    window.removeEventListener("pointerdown", down);
    window.removeEventListener("pointerup", up);
    window.removeEventListener("pointermove", move);
    window.removeEventListener("keydown", keydown);
    state.step = "between";
    return report(trial, events, onset, shown, response, fc, geo);
  }

  // a keyed task (depth pairs, shape categories): the trial's marks blinking as its schedule
  // says (`blink`: the marks of each half-cycle), then all of them steady with their labels
  // and the task's prompt until one of its keys
  function drawLabel(study, text, x, y, geo, beside) {
    const c = marks.getContext("2d"), m = study.marks, d = study.design, s = geo.scale;
    const size = Math.max(14, Math.floor(d.height / 40));
    const pad = Math.max(3, Math.floor(size / 4));
    c.font = size * s + "px sans-serif";
    c.textBaseline = "top";
    const w = c.measureText(text).width / s + 2 * pad, h = size + 2 * pad;
    let left, top;
    if (beside !== null) {
      left = Math.min(Math.max(x + beside + 2, 0), d.width - w);
      top = Math.min(Math.max(y - beside - 2 - h, 0), d.height - h);
    } else {
      left = x - w / 2;
      top = d.height - h - Math.max(8, d.height / 40);
    }
    c.fillStyle = grey(m.probe_outline_code);
    c.fillRect(left * s, top * s, w * s, h * s);
    c.fillStyle = grey(m.probe_code);
    c.fillText(text, (left + pad) * s, (top + pad) * s);
  }
  function drawMarks(study, trial, which, geo, prompt) {
    const beside = study.trial.probe.radius_px + study.trial.probe.outline_px;
    which.forEach((k) => drawProbe(study, trial.marks[k], geo));
    trial.labels.forEach((text, k) => {
      if (text !== null) drawLabel(study, text, trial.marks[k][0], trial.marks[k][1], geo, beside);
    });
    if (prompt) drawLabel(study, study.task.prompt, study.design.width / 2, 0, geo, null);
  }
  async function keyedTrial(study, trial, geo) {
    const fc = frameClock(geo);
    const onset = await present(study, trial, geo, fc, (k) => {
      drawMarks(study, trial, trial.blink[k % trial.blink.length], geo, false);
    });
    clearMarks();
    drawMarks(study, trial, trial.marks.map((_, k) => k), geo, true);
    let shown = null, answer = null, response = null;
    const keydown = (ev) => {
      const name = ev.key.length === 1 ? ev.key.toLowerCase() : "";
      if (response === null && study.task.keys.includes(name)) {
        answer = name;
        response = ev.timeStamp;
        ev.preventDefault();
      }
    };
    window.addEventListener("keydown", keydown);
    state.step = "response";
    state.trial = trial.index;
    while (response === null) {
      const t = await fc.tick();
      if (shown === null) shown = t;
    }
    window.removeEventListener("keydown", keydown);
    state.step = "between";
    return report(trial, [["key", answer, false]], onset, shown, response, fc, geo);
  }
  const RUNNERS = { gauge: gaugeTrial, keyed: keyedTrial };

  // -- the steps before the trials ------------------------------------------------------------
  async function measureRefresh() {
    const t = [];
    for (let k = 0; k < 61; k++) t.push(await frame());
    const d = t.slice(1).map((v, i) => v - t[i]).sort((a, b) => a - b);
    return 1000 / d[Math.floor(d.length / 2)];
  }
  async function checkScenes(study) {
    const results = {};
    for (const [id, s] of Object.entries(study.scenes)) {
      const prog = K.program(gl, study.vertex, s.gbuffer);
      K.setUniforms(gl, prog, s.uniforms);
      K.setScale(gl, prog, 1, study.design.width, study.design.height);
      const words = K.drawGBuffer(gl, prog, study.design.width, study.design.height);
      gl.deleteProgram(prog);
      const r = K.compareSamples(words, study.design.width, study.design.height, s.samples);
      r.pass = r.wrong === 0 && r.depth <= study.tolerances.depth &&
        r.normal <= study.tolerances.normal_deg;
      results[id] = r;
    }
    return results;
  }
  async function cardStep() {
    // a rectangle the participant sizes to a bank card held against the screen
    const card = document.createElement("div");
    card.style.cssText = "position:absolute;left:10%;top:30%;border:2px solid #ccc;background:#444";
    document.body.appendChild(card);
    let width = 320;
    const show = () => {
      card.style.width = width + "px";
      card.style.height = (width * K.CARD_MM[1]) / K.CARD_MM[0] + "px";
      state.cardWidthCss = width;
    };
    show();
    say("Hold a bank card against the screen over the grey rectangle.\n" +
      "Make the rectangle the card's size with the left and right arrow keys (Shift: 10 times faster),\n" +
      "then press Enter.");
    page.style.alignItems = "flex-start";
    state.step = "card";
    for (;;) {
      const ev = await nextKey(["ArrowLeft", "ArrowRight", "Enter"]);
      if (ev.key === "Enter") break;
      width = Math.max(50, width + (ev.key === "ArrowRight" ? 1 : -1) * (ev.shiftKey ? 10 : 1));
      show();
    }
    card.remove();
    page.style.alignItems = "center";
    return K.cardPixelsPerMm(width, window.devicePixelRatio);
  }
  async function blindSpotStep(ppmm) {
    const readings = [];
    const dpr = window.devicePixelRatio;
    const box = document.createElement("div");
    const dot = document.createElement("div");
    const right = window.innerWidth * 0.85;
    box.style.cssText = "position:absolute;width:20px;height:20px;background:#fff;top:50%;left:" + (right - 10) + "px";
    dot.style.cssText = "position:absolute;width:24px;height:24px;border-radius:12px;background:#d00;top:50%";
    document.body.append(box, dot);
    for (let k = 0; k < 5; k++) {
      say("Close your right eye. Look at the white square with your left eye and keep looking at it.\n" +
        "Press Space when the red dot disappears (" + (k + 1) + " of 5).");
      page.style.alignItems = "flex-start";
      state.step = "blindspot";
      let offset = 0, gone = false;
      state.blindSpotOffsetCss = 0;
      const stop = nextKey([" ", "Space"]).then(() => { gone = true; });
      const start = performance.now();
      while (!gone) {
        const t = await frame();
        offset = ((t - start) / 1000) * 60; // CSS px from the square's centre, 60 px a second
        if (right - offset < 20) break;
        dot.style.left = right - offset - 12 + "px";
        state.blindSpotOffsetCss = offset;
      }
      await stop;
      readings.push(offset * dpr);
      state.blindSpotReadings = readings.length;
    }
    box.remove();
    dot.remove();
    page.style.alignItems = "center";
    return K.blindSpotDistance(readings, ppmm);
  }

  async function main() {
    const study = await (await fetch("study.json")).json();
    if (Boolean(study.jatos) !== Boolean(window.jatos)) {
      say(study.jatos ? "This study runs in JATOS: open it with its JATOS study link."
        : "This study runs on quadprobe serve: open it with the link you were given.");
      state.step = "refused";
      return;
    }
    transport = study.jatos ? jatosTransport(study) : serveTransport();
    const wrongLink = transport.problem();
    if (wrongLink) {
      state.problems = [wrongLink];
      await transport.report({ kind: "refused", problems: [wrongLink] });
      say("This link cannot start the study: " + wrongLink + ".\nPlease ask for your link again.");
      state.step = "refused";
      return;
    }
    gl = stage.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
    const problems = K.browserProblems(gl);
    if (problems.length) {
      state.problems = problems;
      await transport.report({ kind: "refused", problems });
      say("This browser cannot show the study exactly: " + problems.join("; ") + ".\n" +
        "Please try another browser or computer.");
      state.step = "refused";
      return;
    }
    say("Checking that this browser draws the stimuli exactly...");
    const checks = await checkScenes(study);
    const failed = Object.entries(checks).filter(([, r]) => !r.pass).map(([id]) => id);
    const debugInfo = gl.getExtension("WEBGL_debug_renderer_info");
    await transport.report({ kind: "checks", scenes: checks, renderer: gl.getParameter(gl.RENDERER),
      unmasked_renderer: debugInfo ? gl.getParameter(debugInfo.UNMASKED_RENDERER_WEBGL) : null,
      user_agent: navigator.userAgent, highp: K.highpPrecision(gl) });
    if (failed.length) {
      state.problems = failed;
      say("This browser does not draw the stimuli exactly (scenes " + failed.join(", ") + ").\n" +
        "Please try another browser or computer.");
      state.step = "refused";
      return;
    }
    // a reload (a closed tab reopened) keeps the geometry measured earlier in this session
    const geoKey = transport.storeKey + ":geometry";
    let measured = null;
    try {
      measured = JSON.parse(localStorage.getItem(geoKey) || "null");
    } catch (e) {
      measured = null;
    }
    if (!measured || measured.dpr !== window.devicePixelRatio) {
      const px = await cardStep();
      measured = { ppmm: px, distance: await blindSpotStep(px), dpr: window.devicePixelRatio,
        card: state.cardWidthCss };
      localStorage.setItem(geoKey, JSON.stringify(measured));
    } else {
      state.cardWidthCss = measured.card;
      state.geometryKept = true;
    }
    const ppmm = measured.ppmm, distance = measured.distance;
    const scale = K.stimulusScale(study.design.z_p, ppmm, distance.distanceMm);
    const width = Math.round(study.design.width * scale), height = Math.round(study.design.height * scale);
    const dpr = window.devicePixelRatio;
    const refreshHz = await measureRefresh();
    const geo = { scale, refreshHz, pxPerMm: ppmm, distance };
    window.quadprobeScale = scale;
    await transport.report({ kind: state.geometryKept ? "geometry kept" : "geometry",
      device_px_per_mm: ppmm, card_width_css: state.cardWidthCss,
      device_pixel_ratio: dpr, viewing_distance_mm: distance.distanceMm, viewing_distance_sd_mm: distance.sdMm,
      blind_spot_readings: distance.n, scale, refresh_hz_measured: refreshHz,
      window_device_px: [window.innerWidth * dpr, window.innerHeight * dpr], stimulus_device_px: [width, height] });
    if (width > window.innerWidth * dpr + 0.5 || height > window.innerHeight * dpr + 0.5) {
      say("The window is too small for the stimulus at your viewing distance: it needs " +
        Math.ceil(width / dpr) + " x " + Math.ceil(height / dpr) + " points and has " +
        window.innerWidth + " x " + window.innerHeight + ".\nMake the window larger (full screen) " +
        "or sit closer, then reload the page.");
      state.step = "too small";
      return;
    }
    for (const c of [stage, marks]) {
      c.width = width;
      c.height = height;
      c.style.width = width / dpr + "px";
      c.style.height = height / dpr + "px";
      c.style.left = (window.innerWidth - width / dpr) / 2 + "px";
      c.style.top = (window.innerHeight - height / dpr) / 2 + "px";
    }
    document.body.style.background = grey(study.design.background_code); // the screen's, all over
    const info = await transport.session();
    window.quadprobeTrials = info.trials;
    flush(); // what a closed tab left unsent
    const kept = unsent().map((t) => t.trial_index);
    let next = Math.max(info.next, confirmedNext(), kept.length ? Math.max(...kept) + 1 : 0);
    state.next = next;
    say(study.instructions);
    state.step = "instructions";
    await nextKey([" ", "Space"]);
    hide();
    epoch = await frame();
    for (let k = next; k < info.trials.length; k++) {
      const trial = info.trials[k];
      if (trial.break_before && k > next) {
        clearMarks();
        clearStage(study.design.background_code);
        say("A break. Press Space to go on.");
        state.step = "break";
        await nextKey([" ", "Space"]);
        hide();
      }
      send(await RUNNERS[study.runner](study, trial, geo));
    }
    clearMarks();
    say("Sending the last trials...");
    state.step = "sending";
    await flush();
    await transport.finish();
    say("Thank you: the study is complete.");
    state.step = "done";
  }

  const start = () => main().catch((e) => {
    state.step = "failed";
    state.problems = [String(e)];
    say("The study stopped: " + e);
  });
  if (window.jatos) window.jatos.onLoad(start);
  else start();
})();
