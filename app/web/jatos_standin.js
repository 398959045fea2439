// The JATOS stand-in's jatos.js (quadprobe.online.standin), for the tests and the bench: the
// part of jatos.js's API that quadprobe's page uses, calling the same publix routes with the
// same bodies and the same retry rules as jatos.js 3.10:
//   - the ID cookie (JATOS_IDS_<n>) names the study result and component result;
//   - GET initData gives the study session data (a JSON text), the study link's query
//     parameters and the properties;
//   - one queue sends every request in order: a failed request is tried again httpRetry times,
//     httpRetryWait ms apart (not after a 400 or a 413), then reported failed, and the queue
//     goes on with the next request;
//   - appendResultData POSTs (submitResultData PUTs) text/plain to resultData,
//     setStudySessionData POSTs the whole JSON text to ../studySessionData, endStudyAjax GETs
//     ../end?successful= once the queue is empty.
// It is not JATOS's jatos.js: a real JATOS serves its own beside every component.
"use strict";

(function () {
  const jatos = (window.jatos = {
    version: "quadprobe stand-in",
    httpTimeout: 30000,
    httpRetry: 5,
    httpRetryWait: 1000,
    studySessionData: {},
    urlQueryParameters: {},
  });
  const here = location.pathname.split("/");
  jatos.studyResultUuid = here[here.length - 3];
  const url = (path) => new URL(path, location.href).toString();

  // the ID cookie of this study result
  for (const row of document.cookie.split("; ")) {
    const eq = row.indexOf("=");
    if (!row.startsWith("JATOS_IDS_") || eq < 0) continue;
    const params = new URLSearchParams(decodeURIComponent(row.slice(eq + 1)));
    if (params.get("studyResultUuid") !== jatos.studyResultUuid) continue;
    params.forEach((value, key) => {
      jatos[key] = value;
    });
  }

  // the request queue: in order, retried, never stopped by a failure
  const queue = [];
  let running = false;
  let idle = [];
  function attempt(req) {
    const abort = new AbortController();
    const timer = setTimeout(() => abort.abort(), jatos.httpTimeout);
    return fetch(req.url, {
      method: req.method, body: req.body, signal: abort.signal,
      headers: req.body === undefined ? {} : { "Content-Type": "text/plain; charset=UTF-8" },
    }).then((r) => r.status, () => 0).finally(() => clearTimeout(timer));
  }
  async function run() {
    running = true;
    while (queue.length) {
      const req = queue[0];
      let status = await attempt(req);
      let left = jatos.httpRetry;
      while (status !== 200 && status !== 400 && status !== 413 && left > 0) {
        left -= 1;
        await new Promise((r) => setTimeout(r, jatos.httpRetryWait));
        status = await attempt(req);
      }
      queue.shift();
      if (status === 200) req.resolve();
      else req.reject(req.method + " to " + req.url + " failed: " + (status || "no answer"));
    }
    running = false;
    const waiting = idle;
    idle = [];
    waiting.forEach((f) => f());
  }
  function send(method, path, body) {
    return new Promise((resolve, reject) => {
      queue.push({ method, url: url(path), body, resolve, reject });
      if (!running) run();
    });
  }
  const drained = () => new Promise((resolve) => (running ? idle.push(resolve) : resolve()));

  jatos.appendResultData = (data) =>
    send("POST", "resultData", typeof data === "string" ? data : JSON.stringify(data));
  jatos.submitResultData = (data) =>
    send("PUT", "resultData", typeof data === "string" ? data : JSON.stringify(data));
  jatos.setStudySessionData = (data) => {
    jatos.studySessionData = data;
    return send("POST", "../studySessionData", JSON.stringify(data));
  };
  jatos.endStudyAjax = async (successful = true, message) => {
    await drained();
    const q = new URLSearchParams({ successful: String(successful) });
    if (typeof message === "string") q.set("message", message);
    return send("GET", "../end?" + q.toString());
  };

  // initData, then the onLoad callbacks
  let loaded = false;
  const waitingOnLoad = [];
  jatos.onLoad = (callback) => (loaded ? callback() : waitingOnLoad.push(callback));
  (async () => {
    for (let k = 0; ; k++) {
      try {
        const r = await fetch(url("initData"));
        if (r.status !== 200) throw new Error("initData: " + r.status);
        const init = await r.json();
        try {
          jatos.studySessionData = JSON.parse(init.studySessionData) || {};
        } catch (e) {
          jatos.studySessionData = {};
        }
        jatos.urlQueryParameters = init.urlQueryParameters || {};
        jatos.studyProperties = init.studyProperties;
        jatos.componentProperties = init.componentProperties;
        jatos.componentList = init.componentList;
        break;
      } catch (e) {
        if (k >= jatos.httpRetry) throw e;
        await new Promise((r) => setTimeout(r, jatos.httpRetryWait));
      }
    }
    loaded = true;
    waitingOnLoad.splice(0).forEach((f) => f());
  })();
})();
