// Hash router: #/<page>/<path...>?<query>. Each page module exports render(root, ctx)
// and may return a cleanup function (stop polling, purge charts) run on navigation.
import { api, ApiError, urls } from "./api.js";
import { el } from "./dom.js";
import { preloadPlotly, purge } from "./plot.js";

const PAGES = {
  "": () => import("./pages/overview.js"),
  "3d": () => import("./pages/viewer3d.js"),
  axis: () => import("./pages/axis.js"),
  params: () => import("./pages/params.js"),
  ae: () => import("./pages/ae.js"),
  uploads: () => import("./pages/uploads.js"),
  alarms: () => import("./pages/alarms.js"),
  machines: () => import("./pages/machines.js"),
  login: () => import("./pages/login.js"),
};
// Pages that draw charts: Plotly starts loading as soon as one is opened.
const CHART_PAGES = new Set(["", "axis", "params", "ae"]);
const TITLES = { "": "Overview", "3d": "3D view", axis: "Axis view", params: "Parameter editor", ae: "Acoustic emission", uploads: "Uploads", alarms: "Alarms", machines: "Machines", login: "Log in" };

let cleanup = null;
let generation = 0;
let who = null; // the caller from /auth/me (null: not known, or a server without logins)

export function parseHash(hash) {
  const raw = hash.replace(/^#\/?/, "");
  const [path, qs = ""] = raw.split("?");
  const parts = path.split("/").filter(Boolean).map(decodeURIComponent);
  return { page: parts[0] || "", path: parts.slice(1), query: Object.fromEntries(new URLSearchParams(qs)) };
}

async function route() {
  const mine = ++generation;
  const ctx = parseHash(window.location.hash);
  const root = document.getElementById("view");
  document.body.dataset.ready = "false";
  if (cleanup) { try { cleanup(); } catch (e) { console.warn(e); } cleanup = null; }
  purge(root);
  showRoleHint(null);
  updateLoginLink();
  const loader = PAGES[ctx.page];
  if (CHART_PAGES.has(ctx.page)) preloadPlotly();
  document.body.dataset.page = ctx.page || "overview";
  for (const a of document.querySelectorAll("nav a")) {
    if (a.dataset.nav === (ctx.page || "overview")) a.setAttribute("aria-current", "page"); else a.removeAttribute("aria-current");
  }
  if (!loader) {
    root.replaceChildren(el("p", { class: "notice error", role: "alert" }, `No page "${ctx.page}".`));
    document.body.dataset.ready = "true";
    return;
  }
  document.title = `${TITLES[ctx.page]} · AxisWatch`;
  root.replaceChildren(el("p", { class: "muted" }, "Loading…"));
  try {
    const mod = await loader();
    if (mine !== generation) return;
    root.replaceChildren();
    const done = await mod.render(root, ctx.page === "login" ? loginContext(ctx) : ctx);
    if (mine !== generation) { if (typeof done === "function") done(); return; }
    cleanup = typeof done === "function" ? done : null;
  } catch (e) {
    console.warn(e);
    if (mine !== generation) return;
    root.append(el("p", { class: "notice error", role: "alert" }, `Could not load this page: ${e.message}`));
  }
  document.body.dataset.ready = "true";
}

function showHealth() {
  const health = document.getElementById("health");
  api.health()
    .then((h) => { health.textContent = `service ${h.status}, database ${h.database}, v${h.version}`; health.className = "health ok"; })
    .catch((e) => { health.textContent = `service unreachable: ${e.message}`; health.className = "health bad"; });
}

/** Where "Log in" returns to: the page being looked at (not the login page itself). */
const here = () => (window.location.hash.startsWith("#/") ? window.location.hash : "#/");

function loginLink(id = "login-link") {
  return el("a", { href: urls.login(here()), class: "login-link", id }, "Log in");
}

function updateLoginLink() {
  const link = document.getElementById("login-link");
  if (link) link.setAttribute("href", urls.login(here()));
}

/**
 * The header's login control, on every page: "Log in" (a link to #/login) when nobody or the
 * read-only local viewer is calling, "Log out (user, role)" for a browser session. Resolves
 * the caller; {loginRequired} when the server wants a login; null when it has no logins (404).
 */
async function showUser() {
  const box = document.getElementById("user");
  try {
    who = await api.me();
    document.body.dataset.role = who.role;
    if (who.kind === "session") {
      const out = el("button", { type: "button", class: "small", id: "logout", onclick: logOut }, `Log out (${who.name}, ${who.role})`);
      box.replaceChildren(out);
    } else {
      // The local viewer (read-only, --local-viewer) or a token: logging in gives a user's role.
      box.replaceChildren(el("span", { class: "who" }, `${who.name} (${who.role})`), " ", loginLink());
    }
    return who;
  } catch (e) {
    who = null;
    delete document.body.dataset.role;
    if (e instanceof ApiError && e.status === 401) {
      box.replaceChildren(el("span", { class: "who" }, "not logged in"), " ", loginLink());
      return { loginRequired: true };
    }
    box.replaceChildren();
    return null; // no auth on this server (404) or unreachable: pages say so themselves
  }
}

async function logOut() {
  await api.logout().catch(() => null);
  // Back to what an anonymous visitor sees (the local viewer, or the login form).
  window.location.reload();
}

/** The login page's context: who is calling now, and where to go once logged in. */
function loginContext(ctx, reason) {
  const next = ctx.query?.next;
  return {
    ...ctx,
    reason,
    who,
    onLogin: async () => {
      await showUser();
      // From #/login: to the page it was opened from; from a 401 on a page: that page again.
      if (document.body.dataset.page === "login" && parseHash(window.location.hash).page === "login") {
        window.location.hash = next && next.startsWith("#/") && !next.startsWith("#/login") ? next : "#/";
      } else {
        route();
      }
    },
  };
}

/** A refusal for too small a role, with the way out: log in as a user who has it. */
function showRoleHint(detail) {
  let box = document.getElementById("role-hint");
  if (!detail) { box?.remove(); return; }
  if (!box) {
    box = el("div", { id: "role-hint", class: "notice error role-hint", role: "alert" });
    document.getElementById("view").before(box);
  }
  const text = detail.charAt(0).toUpperCase() + detail.slice(1);
  const current = who?.kind === "session" ? ` (logged in as ${who.name})` : "";
  box.replaceChildren(`${text}${current}. `, loginLink("role-hint-login"), " as a user who has that role.");
}

async function showLogin(reason) {
  generation += 1;
  if (cleanup) { try { cleanup(); } catch (e) { console.warn(e); } cleanup = null; }
  const root = document.getElementById("view");
  purge(root);
  const mod = await import("./pages/login.js");
  root.replaceChildren();
  document.body.dataset.page = "login";
  await mod.render(root, loginContext(parseHash(window.location.hash), reason));
  document.body.dataset.ready = "true";
}

window.addEventListener("hashchange", route);
window.addEventListener(api.LOGIN_REQUIRED, (e) => {
  if (document.body.dataset.page !== "login") showLogin(e.detail);
});
window.addEventListener(api.ROLE_REQUIRED, (e) => showRoleHint(e.detail));
if (CHART_PAGES.has(parseHash(window.location.hash).page)) preloadPlotly();
showHealth();
// #/login is a page of its own in every mode; elsewhere a server that wants a login shows it.
showUser().then((caller) => (caller?.loginRequired && parseHash(window.location.hash).page !== "login" ? showLogin("Log in to see the machines.") : route()));
