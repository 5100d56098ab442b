// Log in (browser session): username and password; the server sets an HttpOnly cookie.
import { api } from "../api.js";
import { el, field, notice, section } from "../dom.js";

export async function render(root, { reason, onLogin }) {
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
  root.append(section("Log in", "login", reason ? notice(reason) : null, form, msg));
  user.focus();
}
