// Log in (browser session): username and password; the server sets an HttpOnly cookie.
// Reached from the header's "Log in" (#/login, in every mode) or shown in place when a page
// gets a 401. Says who is reading now (the read-only local viewer, a user), and on a first
// run, when no user exists yet, exactly how to create one.
import { api, optional } from "../api.js";
import { el, field, notice, section } from "../dom.js";

const ROLES_TEXT = "viewer reads; engineer also acknowledges alarms, uploads, calibrates and edits parameters; admin also manages users and tokens";

/** The first-run hint: the CLI command (backend/commands/accounts.py) for this server. */
function firstRun(command) {
  return el("div", { id: "first-run", class: "notice warn", role: "status" },
    el("strong", {}, "No user exists yet. "),
    "Create the first one on the server, in the environment that runs ", el("code", {}, "axiswatch serve"),
    " (under docker compose: in the app's container, with ", el("code", {}, "docker compose exec"), "); it asks for the password:",
    el("pre", { class: "command" }, el("code", { id: "first-user-command" }, command)),
    "Then log in here with that name and password. More users: the same command with another ",
    el("code", {}, "--username"), " and ", el("code", {}, "--role"), " (viewer, engineer or admin).");
}

function caller(who) {
  if (!who) return null;
  if (who.kind === "local") {
    return notice(`You are reading as the local viewer: read-only, for this computer without a login. Log in to change anything (${ROLES_TEXT}).`);
  }
  if (who.kind === "session") return notice(`You are logged in as ${who.name} (${who.role}). Log in below as another user, or log out in the header.`);
  return notice(`You are calling as ${who.name} (${who.role}).`);
}

export async function render(root, { reason, onLogin, who = null }) {
  const user = el("input", { id: "login-username", type: "text", autocomplete: "username", required: true });
  const pass = el("input", { id: "login-password", type: "password", autocomplete: "current-password", required: true });
  const msg = el("div", { id: "login-message", "aria-live": "polite" });
  const form = el("form", { class: "inline-form", "aria-label": "Log in" }, field("Username", user), field("Password", pass),
    el("button", { type: "submit" }, "Log in"));
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    try {
      await api.login(user.value, pass.value);
      pass.value = "";
      await onLogin();
    } catch (err) {
      msg.replaceChildren(notice(err.message, "error"));
    }
  });
  // An older server without /auth/status (404): no first-run hint, the form still works.
  const status = await optional(api.authStatus()).catch(() => null);
  const hint = status && !status.users_exist && status.first_user_command ? firstRun(status.first_user_command) : null;
  root.append(section("Log in", "login", reason ? notice(reason) : null, caller(who), hint, form, msg));
  user.focus();
}
