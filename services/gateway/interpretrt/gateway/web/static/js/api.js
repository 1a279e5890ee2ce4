// The public API as the pages use it: bearer tokens, the one error shape, SSE over fetch.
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

// `request(path, {method, json, bytes, as, secret})`: `as` is "json" (default), "bytes" or
// "none"; `secret` defaults to the participant's token.
export async function request(path, options = {}) {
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
  let response;
  try {
    response = await fetch(API + path, { method: options.method || "GET", headers, body });
  } catch (error) {
    throw new ApiFailure(0, "network", `the server does not answer (${error.message})`, null);
  }
  if (!response.ok) {
    const error = await failure(response);
    // Pages listen for this to turn their teaching controls off (see teaching.js).
    if (STAGE_CODES.has(error.code)) {
      window.dispatchEvent(new CustomEvent("interpret:stage", { detail: error.details }));
    }
    throw error;
  }
  if (options.as === "bytes") return new Uint8Array(await response.arrayBuffer());
  if (options.as === "none" || response.status === 204) return null;
  return response.json();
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
export async function followJob(jobId, onEvent, signal) {
  const response = await fetch(`${API}/jobs/${encodeURIComponent(jobId)}/events`, {
    headers: { Authorization: `Bearer ${session()?.token}`, Accept: "text/event-stream" },
    signal,
  });
  if (!response.ok) throw await failure(response);
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += value;
    let cut;
    while ((cut = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, cut);
      buffer = buffer.slice(cut + 2);
      const event = parseEvent(block);
      if (event) onEvent(event.name, event.data);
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
