// The only module that knows URLs. Every call returns parsed JSON or throws ApiError.
const BASE = "/api/v1";

/** An API error: HTTP status, the server's {detail, field} message. */
export class ApiError extends Error {
  constructor(status, detail, field = null) {
    super(detail);
    this.status = status;
    this.field = field;
  }
  /** The endpoint does not exist (yet) or has nothing for this resource. */
  get notAvailable() { return this.status === 404 || this.status === 405 || this.status === 501; }
}

function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== "") q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `?${s}` : "";
}

// Browser sessions: the CSRF token from /auth/login or /auth/me goes on every state-changing
// request. A 401 anywhere asks the app (an event) to show the login form; a 403 for too small
// a role ("this needs the engineer role; you are viewer") asks it to offer the login link.
let csrfToken = null;
const LOGIN_REQUIRED = "axiswatch:login-required";
const ROLE_REQUIRED = "axiswatch:role-required";
// The server's role refusals (backend/api/auth.py) end "; you are <role>"; CSRF ones do not.
const ROLE_REFUSAL = /\brole\b.*; you are \w+/;

function unauthorized(detail) {
  window.dispatchEvent(new CustomEvent(LOGIN_REQUIRED, { detail }));
}

function refused(status, detail) {
  if (status === 403 && ROLE_REFUSAL.test(detail)) window.dispatchEvent(new CustomEvent(ROLE_REQUIRED, { detail }));
}

async function request(method, path, body) {
  const init = { method, headers: { Accept: "application/json" } };
  if (method !== "GET" && csrfToken) init.headers["X-CSRF-Token"] = csrfToken;
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(BASE + path, init);
  } catch (e) {
    throw new ApiError(0, `the server is unreachable (${e.message})`);
  }
  const data = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = typeof data.detail === "string" ? data.detail : `${response.status} ${response.statusText}`;
    if (response.status === 401 && !path.startsWith("/auth/")) unauthorized(detail);
    refused(response.status, detail);
    throw new ApiError(response.status, detail, data.field ?? null);
  }
  return data;
}

const get = (path) => request("GET", path);
const post = (path, body = {}) => request("POST", path, body);
const enc = encodeURIComponent;

/** Resolve to null instead of throwing when the endpoint answers 404/405 ("not available"). */
export async function optional(promise) {
  try {
    return await promise;
  } catch (e) {
    if (e instanceof ApiError && e.notAvailable) return null;
    throw e;
  }
}

/** POST a file as the raw request body (not multipart); parsed JSON or ApiError. */
async function postFile(path, file) {
  const headers = { Accept: "application/json", "Content-Type": "application/octet-stream" };
  if (csrfToken) headers["X-CSRF-Token"] = csrfToken;
  let response;
  try {
    response = await fetch(BASE + path, { method: "POST", headers, body: file });
  } catch (e) {
    throw new ApiError(0, `the server is unreachable (${e.message})`);
  }
  const data = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = typeof data.detail === "string" ? data.detail : `${response.status} ${response.statusText}`;
    if (response.status === 401) unauthorized(detail);
    refused(response.status, detail);
    throw new ApiError(response.status, detail, data.field ?? null);
  }
  return data;
}

/**
 * POST a multipart upload with XMLHttpRequest so the page can show upload progress.
 * onProgress(fraction 0..1); resolves {status, body}; never rejects for HTTP errors.
 */
function uploadFile(formData, onProgress) {
  return new Promise((resolve) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", `${BASE}/uploads`);
    xhr.setRequestHeader("Accept", "application/json");
    if (csrfToken) xhr.setRequestHeader("X-CSRF-Token", csrfToken);
    xhr.responseType = "json";
    xhr.upload.addEventListener("progress", (e) => {
      if (e.lengthComputable) onProgress(e.loaded / e.total);
    });
    xhr.addEventListener("load", () => {
      if (xhr.status === 401) unauthorized(xhr.response?.detail || "log in to upload");
      if (typeof xhr.response?.detail === "string") refused(xhr.status, xhr.response.detail);
      resolve({ status: xhr.status, body: xhr.response || {} });
    });
    xhr.addEventListener("error", () => resolve({ status: 0, body: { detail: "network error: the upload did not reach the server" } }));
    xhr.send(formData);
  });
}

/** The first `bytes` of a stored upload's file: {bytes: Uint8Array, truncated} (to map its columns again). */
async function uploadHead(id, bytes = 65536) {
  let response;
  try {
    response = await fetch(`${BASE}/uploads/${id}/content`, { headers: { Range: `bytes=0-${bytes - 1}` } });
  } catch (e) {
    throw new ApiError(0, `the server is unreachable (${e.message})`);
  }
  if (!response.ok) throw new ApiError(response.status, `${response.status} ${response.statusText}`);
  // The server may ignore Range: read no more than asked for, then stop the download.
  const reader = response.body.getReader();
  const parts = [];
  let size = 0;
  while (size < bytes) {
    const { done, value } = await reader.read();
    if (done) break;
    parts.push(value);
    size += value.length;
  }
  const truncated = size >= bytes;
  reader.cancel().catch(() => null);
  const all = new Uint8Array(size);
  let at = 0;
  for (const p of parts) { all.set(p, at); at += p.length; }
  return { bytes: all.subarray(0, bytes), truncated };
}

export const api = {
  LOGIN_REQUIRED,
  ROLE_REQUIRED,
  /** Open: {users_exist, local_viewer, first_user_command (while no user exists)}. */
  authStatus: () => get("/auth/status"),
  /** Who is calling; keeps the session's CSRF token. 404: this server has no logins. */
  me: async () => {
    const who = await get("/auth/me");
    csrfToken = who.csrf_token ?? null;
    return who;
  },
  login: async (username, password) => {
    const who = await post("/auth/login", { username, password });
    csrfToken = who.csrf_token ?? null;
    return who;
  },
  logout: async () => {
    const out = await post("/auth/logout");
    csrfToken = null;
    return out;
  },
  health: () => get("/health"),
  machines: () => get("/machines"),
  machine: (name) => get(`/machines/${enc(name)}`),
  createMachine: (body) => post("/machines", body),
  addAxis: (machine, body) => post(`/machines/${enc(machine)}/axes`, body),
  editAxis: (machine, axis, body) => request("PATCH", `/machines/${enc(machine)}/axes/${enc(axis)}`, body),
  removeAxis: (machine, axis) => request("DELETE", `/machines/${enc(machine)}/axes/${enc(axis)}`),
  /** A machine-data file (File/Blob) as the body; mdAxis picks one axis of a multi-axis file. */
  attachMachineData: (machine, axis, file, mdAxis) =>
    postFile(`/machines/${enc(machine)}/axes/${enc(axis)}/machine-data${query({ md_axis: mdAxis, filename: file.name })}`, file),
  driveTemplates: () => get("/drive-templates"),
  uploads: ({ machine, axis, limit = 200, offset } = {}) => get(`/uploads${query({ machine, axis, limit, offset })}`),
  upload: (id) => get(`/uploads/${id}`),
  retry: (id) => post(`/uploads/${id}/retry`),
  editUpload: (id, body) => request("PATCH", `/uploads/${id}`, body),
  /** Removes the upload (and the uploads made from its file): {deleted: [ids], message}. */
  deleteUpload: (id) => request("DELETE", `/uploads/${id}`),
  /** Uploads the server refused (nothing stored), newest first. */
  refusals: ({ machine, axis, limit = 50 } = {}) => get(`/uploads/refusals${query({ machine, axis, limit })}`),
  audit: ({ limit = 100 } = {}) => get(`/audit${query({ limit })}`),
  uploadHead,
  uploadFile,
  trace: (id, { signals, maxPoints = 2000, tMin, tMax } = {}) =>
    get(`/uploads/${id}/trace${query({ signals: signals?.join(","), max_points: maxPoints, t_min: tMin, t_max: tMax })}`),
  comparison: (id, maxPoints = 2000) => get(`/uploads/${id}/comparison${query({ max_points: maxPoints })}`),
  compare: (id, body) => post(`/uploads/${id}/compare`, body),
  jobs: ({ status, limit = 50 } = {}) => get(`/jobs${query({ status, limit })}`),
  calibrate: (machine, axis, body) => post(`/axes/${enc(machine)}/${enc(axis)}/calibrate`, body),
  parameters: (machine, axis) => get(`/axes/${enc(machine)}/${enc(axis)}/parameters`),
  saveParameters: (machine, axis, body) => post(`/axes/${enc(machine)}/${enc(axis)}/parameters`, body),
  simulate: (body) => post("/simulate", body),
  features: (id) => get(`/uploads/${id}/features`),
  waveform: (id, record = 0, maxPoints = 4000, { tMin, tMax } = {}) =>
    get(`/uploads/${id}/waveform${query({ record, max_points: maxPoints, t_min: tMin, t_max: tMax })}`),
  spectrum: (id, record = 0) => get(`/uploads/${id}/spectrum${query({ record })}`),
  /** Envelope against nut position; `x0M` (m, optional) is where the record starts on the stroke. */
  aePosition: (id, record = 0, x0M = null) => get(`/uploads/${id}/ae-position${query({ record, x0_m: x0M })}`),
  axisHealth: (machine, axis) => get(`/machines/${enc(machine)}/axes/${enc(axis)}/health`),
  trends: (machine, axis, { feature = "rms", direction } = {}) =>
    get(`/machines/${enc(machine)}/axes/${enc(axis)}/trends${query({ feature, direction })}`),
  alarms: () => get("/alarms"),
  ackAlarm: (id) => post(`/alarms/${id}/ack`),
  clearAlarm: (id) => post(`/alarms/${id}/clear`),
  viewer: () => get("/viewer"),
  viewerTrace: (uploadId) => post("/viewer/trace", { upload_id: uploadId }),
  viewerAnimation: (body) => post("/viewer/animation", body),
  viewerPlayback: (body) => post("/viewer/playback", body),
  viewerHealth: (classes) => post("/viewer/health", { classes }),
  recordings: () => get("/viewer/recordings"),
};

export const urls = {
  uploadContent: (id) => `${BASE}/uploads/${id}/content`,
  uploadEdit: (id) => `#/uploads?edit=${id}`,
  viser: "/viser/",
  // The content-hashed bundle index.html preloads (backend/api/routes/frontend.py names it).
  plotly: document.getElementById("plotly-bundle")?.getAttribute("href") ?? "/static/vendor/plotly-axiswatch.min.js",
  docs: "/docs",
  redoc: "/redoc",
  /** The login page; `next` (a "#/..." hash) is where it returns after logging in. */
  login: (next) => (next && next.startsWith("#/") && !next.startsWith("#/login") ? `#/login?next=${enc(next)}` : "#/login"),
  axisView: (machine, axis, uploadId) => `#/axis/${enc(machine)}/${enc(axis)}${uploadId ? `?upload=${uploadId}` : ""}`,
  paramsView: (machine, axis, uploadId) => `#/params/${enc(machine)}/${enc(axis)}${uploadId ? `?upload=${uploadId}` : ""}`,
  aeView: (uploadId, record, x0Mm) => `#/ae?upload=${uploadId}${record ? `&record=${record}` : ""}${x0Mm !== undefined && x0Mm !== null && x0Mm !== "" ? `&x0_mm=${enc(x0Mm)}` : ""}`,
};
