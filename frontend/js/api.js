// The only module that knows URLs.
const BASE = "/api/v1";

async function getJSON(path) {
  const response = await fetch(BASE + path, { headers: { Accept: "application/json" } });
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    throw new Error(body.detail || `${response.status} ${response.statusText}`);
  }
  return body;
}

export const api = {
  health: () => getJSON("/health"),
  machines: () => getJSON("/machines"),
  uploads: (limit = 200) => getJSON(`/uploads?limit=${limit}`),
  uploadContentUrl: (id) => `${BASE}/uploads/${id}/content`,
};
