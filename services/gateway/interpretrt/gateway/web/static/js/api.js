// The public API as the pages use it: bearer tokens, the one error shape, SSE over fetch,
// NDJSON streams, and waiting out a server that does not answer (one banner, retries).
// Nothing else in the pages builds URLs under /api/v1 or reads the token store directly.

export const API = "/api/v1";
const TOKEN_KEY = "interpret.participant";
const KEY_KEY = "interpret.experimenter-key";
// Set when this browser's participant left the study (the page then forgets their token), so a
// page opened later shows the withdrawn page, not the join page.
const WITHDRAWN_KEY = "interpret.withdrawn";
// Refusals that mean "the study moved on" (e.g. the agent was submitted in another tab).
const STAGE_CODES = new Set(["teaching_closed", "wrong_stage"]);

export class ApiFailure extends Error {
  constructor(status, code, message, details) {
    super(message);
    this.status = status;
    this.code = code;
    this.details = details;
  }
}

// --- who is signed in ---------------------------------------------------------------------
export function session() {
  try {
    return JSON.parse(localStorage.getItem(TOKEN_KEY) || "null");
  } catch {
    return null;
  }
}
export function saveSession(joined) {
  localStorage.setItem(TOKEN_KEY, JSON.stringify(joined));
}
export function signOut() {
  localStorage.removeItem(TOKEN_KEY);
}
export function markWithdrawn(declined = false) {
  signOut();
  localStorage.setItem(WITHDRAWN_KEY, declined ? "declined" : "withdrew");
}
// "declined", "withdrew", or null.
export function withdrawnHere() {
  return localStorage.getItem(WITHDRAWN_KEY);
}
export function forgetWithdrawal() {
  localStorage.removeItem(WITHDRAWN_KEY);
}
export function experimenterKey() {
  return sessionStorage.getItem(KEY_KEY);
}
export function saveExperimenterKey(key) {
  sessionStorage.setItem(KEY_KEY, key);
}
export function forgetExperimenterKey() {
  sessionStorage.removeItem(KEY_KEY);
}

// --- requests -----------------------------------------------------------------------------
async function failure(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    /* not JSON: fall through to the status text */
  }
  const error = body && body.error;
  const message = error ? error.message : `${response.status} ${response.statusText}`;
  return new ApiFailure(response.status, error ? error.code : "http_error", message,
    error ? error.details : null);
}

// --- a server that does not answer ---------------------------------------------------------
// A request that gets no answer (the gateway is restarting, the network dropped) waits and is
// sent again, with backoff, while one banner says so; the page's own state (what was typed, the
// button pressed) stays as it is, so nothing is lost. The banner goes as soon as anything answers.
const RETRY_DELAYS_MS = [500, 1000, 2000, 4000, 8000]; // then every 8 s
const GIVE_UP_MS = 15 * 60 * 1000;
const BANNER_ID = "server-banner";
// Statuses a proxy in front of the gateway answers while the gateway is away. The gateway's own
// 503s carry the error envelope: those are real answers, shown as they are.
const PROXY_OUTAGE = new Set([502, 503, 504]);

export function retryDelay(attempt) {
  return RETRY_DELAYS_MS[Math.min(attempt, RETRY_DELAYS_MS.length - 1)];
}

function outageBanner(show) {
  let banner = document.getElementById(BANNER_ID);
  if (!show) {
    if (banner) banner.hidden = true;
    return;
  }
  if (!banner) {
    banner = document.createElement("div");
    banner.id = BANNER_ID;
    banner.className = "server-banner";
    banner.setAttribute("role", "alert");
    const title = document.createElement("strong");
    title.textContent = "The server is not answering — retrying…";
    const detail = document.createElement("span");
    detail.textContent = " What you have done on this page is kept and sent as soon as it answers again.";
    banner.append(title, detail);
    document.body.prepend(banner);
  }
  banner.hidden = false;
}

export function serverDown() {
  document.body.dataset.server = "down";
  outageBanner(true);
}

export function serverAnswered() {
  if (document.body.dataset.server !== "down") return;
  document.body.dataset.server = "up";
  outageBanner(false);
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

async function isProxyOutage(response) {
  if (!PROXY_OUTAGE.has(response.status)) return false;
  try {
    const body = await response.clone().json();
    return !(body && body.error);
  } catch {
    return true; // not our envelope: not the gateway speaking
  }
}

// `fetch` until something answers: a network failure (or a proxy's "bad gateway") waits and tries
// again. Throws ApiFailure "network" only after GIVE_UP_MS, or at once when `signal` aborts.
export async function fetchAnswered(url, init = {}) {
  const began = Date.now();
  for (let attempt = 0; ; attempt++) {
    let response = null;
    let reason = "";
    try {
      response = await fetch(url, init);
      if (await isProxyOutage(response)) {
        reason = `${response.status} ${response.statusText}`;
        response = null;
      }
    } catch (error) {
      if (init.signal?.aborted) throw error;
      reason = error.message;
    }
    if (response) {
      serverAnswered();
      return response;
    }
    serverDown();
    if (Date.now() - began > GIVE_UP_MS) {
      throw new ApiFailure(0, "network", `the server has not answered for ${Math.round(GIVE_UP_MS / 60000)} minutes (${reason}); reload the page when it is back`, null);
    }
    await sleep(retryDelay(attempt));
  }
}

// A key that makes a repeated POST the same request where the route honours it (train-and-test):
// a retry after a lost answer then finds the job the first attempt made instead of a second one.
function idempotencyKey() {
  const bytes = new Uint8Array(16);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

// `request(path, {method, json, bytes, as, secret})`: `as` is "json" (default), "bytes" or
// "none"; `secret` defaults to the participant's token. Waits (with the banner) while the
// server does not answer.
export async function request(path, options = {}) {
  const { headers, body, method } = prepared(options);
  const response = await fetchAnswered(API + path, { method, headers, body });
  if (!response.ok) throw await refused(response);
  if (options.as === "bytes") return new Uint8Array(await response.arrayBuffer());
  if (options.as === "none" || response.status === 204) return null;
  return wholeList(await response.json(), response, headers);
}

// A list the gateway sends in pages (`Link: <...>; rel="next"`, docs/api.md) is read to its end:
// the pages always show whole lists, however long a study runs.
async function wholeList(items, response, headers) {
  let next = nextPage(response);
  while (next && Array.isArray(items)) {
    const more = await fetchAnswered(next, { method: "GET", headers });
    if (!more.ok) throw await refused(more);
    items = items.concat(await more.json());
    next = nextPage(more);
  }
  return items;
}

function nextPage(response) {
  const match = (response.headers.get("Link") || "").match(/<([^>]+)>\s*;\s*rel="next"/);
  return match ? match[1] : null;
}

function prepared(options) {
  const headers = {};
  const secret = options.secret === undefined ? session()?.token : options.secret;
  if (secret) headers.Authorization = `Bearer ${secret}`;
  let body;
  if (options.json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(options.json);
  } else if (options.bytes !== undefined) {
    headers["Content-Type"] = "application/octet-stream";
    body = options.bytes;
  }
  const method = options.method || "GET";
  if (method === "POST") headers["Idempotency-Key"] = idempotencyKey();
  return { headers, body, method };
}

async function refused(response) {
  const error = await failure(response);
  // Pages listen for this to turn their teaching controls off (see teaching.js).
  if (STAGE_CODES.has(error.code)) {
    window.dispatchEvent(new CustomEvent("interpret:stage", { detail: error.details }));
  }
  return error;
}

// A POST answered with NDJSON (a streamed test drive): `onLine(line)` for each line as it comes;
// returns the last line. An `error` line is thrown as the ApiFailure it stands for. A stream
// cut short (the server went away mid-way) throws ApiFailure "interrupted": it is not retried,
// since what the server did with it is unknown.
export async function streamLines(path, options = {}, onLine = () => {}) {
  const { headers, body, method } = prepared({ method: "POST", ...options });
  headers.Accept = "application/x-ndjson";
  const response = await fetchAnswered(API + path, { method, headers, body, signal: options.signal });
  if (!response.ok) throw await refused(response);
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  let last = null;
  for (;;) {
    let chunk;
    try {
      chunk = await reader.read();
    } catch (error) {
      if (options.signal?.aborted) throw error;
      serverDown();
      setTimeout(probeUntilAnswered, retryDelay(0));
      throw new ApiFailure(0, "interrupted", "the server stopped answering in the middle", null);
    }
    if (chunk.done) break;
    buffer += chunk.value;
    const lines = buffer.split("\n");
    buffer = lines.pop();
    for (const text of lines) {
      if (!text.trim()) continue;
      last = JSON.parse(text);
      if (last.type === "error") {
        const e = last.error || {};
        const error = new ApiFailure(last.status || 500, e.code || "http_error", e.message || "the request failed", e.details ?? null);
        if (STAGE_CODES.has(error.code)) window.dispatchEvent(new CustomEvent("interpret:stage", { detail: error.details }));
        throw error;
      }
      onLine(last);
    }
  }
  if (!last || last.type !== "result") {
    throw new ApiFailure(0, "interrupted", "the answer ended before it was complete", null);
  }
  return last;
}

// After a stream broke: ask until the server answers, so the banner goes when it is back.
async function probeUntilAnswered() {
  try {
    await fetchAnswered("/health", { cache: "no-store" });
  } catch {
    /* gave up; the banner stays */
  }
}

export function asExperimenter(path, options = {}) {
  return request(path, { ...options, secret: experimenterKey() });
}

// A participant page: back to the join page when nobody is signed in or the token is void.
export async function requireParticipant() {
  if (!session()) {
    location.replace(withdrawnHere() ? "/withdrawn" : "/");
    return null;
  }
  try {
    const me = await request("/me");
    saveSession({ ...session(), condition: me.condition });
    return me;
  } catch (error) {
    if (error.status === 401) {
      signOut();
      location.replace(withdrawnHere() ? "/withdrawn" : "/?expired=1");
      return null;
    }
    throw error;
  }
}

// --- job progress (SSE over fetch: EventSource cannot send the bearer header) ------------
// The train-and-test chain as the server's one table has it (`queues.STEPS`): its steps in
// order, and for each stage a progress event names, its step and the part of that step's bar
// it fills ([start, end] in 0-1). Read once per page.
let chainTable = null;
export function chainSteps() {
  chainTable ??= request("/train-and-test/steps").then((steps) => {
    const stepOf = {};
    const span = {};
    for (const step of steps) {
      const total = step.stages.reduce((sum, stage) => sum + stage.share, 0) || 1;
      let start = 0;
      for (const stage of step.stages) {
        stepOf[stage.name] = step.name;
        span[stage.name] = [start / total, (start + stage.share) / total];
        start += stage.share;
      }
    }
    return { steps: steps.map((step) => step.name), stepOf, span };
  }).catch((error) => {
    chainTable = null; // a failed read is tried again by the next caller
    throw error;
  });
  return chainTable;
}

// Follows until the `end` event: a stream that breaks (the gateway restarted) is opened again
// with backoff, and the server's `snapshot` on the new stream says where the job got to.
export async function followJob(jobId, onEvent, signal) {
  for (let attempt = 0; ; attempt++) {
    const response = await fetchAnswered(`${API}/jobs/${encodeURIComponent(jobId)}/events`, {
      headers: { Authorization: `Bearer ${session()?.token}`, Accept: "text/event-stream" },
      signal,
    });
    if (!response.ok) throw await failure(response);
    let ended = false;
    try {
      ended = await readEvents(response, (name, data) => {
        attempt = 0;
        if (name === "end") ended = true;
        onEvent(name, data);
      });
    } catch (error) {
      if (signal?.aborted) throw error;
    }
    if (ended) return;
    serverDown(); // the stream broke before the job ended
    await sleep(retryDelay(attempt));
  }
}

// Reads one SSE stream to its end; true once an `end` event came.
async function readEvents(response, onEvent) {
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  let ended = false;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return ended;
    buffer += value;
    let cut;
    while ((cut = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, cut);
      buffer = buffer.slice(cut + 2);
      const event = parseEvent(block);
      if (!event) continue;
      if (event.name === "end") ended = true;
      onEvent(event.name, event.data);
    }
  }
}

function parseEvent(block) {
  let name = "message";
  const data = [];
  for (const line of block.split("\n")) {
    if (line.startsWith(":")) continue; // a keep-alive comment
    if (line.startsWith("event:")) name = line.slice(6).trim();
    else if (line.startsWith("data:")) data.push(line.slice(5).trim());
  }
  if (!data.length) return null;
  return { name, data: JSON.parse(data.join("\n")) };
}

// --- the live-driving socket --------------------------------------------------------------
export function driveSocketUrl() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const token = encodeURIComponent(session()?.token || "");
  return `${scheme}//${location.host}${API}/drive?token=${token}`;
}
