import { api, errorMessage } from "../api/client";
import { clear, el, errorBox } from "../lib/dom";
import type { Cleanup, PageContext } from "./page";

export function renderLogin(root: HTMLElement, next: string, ctx: PageContext): Cleanup {
  document.title = "Log in – RegenLab";
  const email = el("input", { type: "email", name: "email", autocomplete: "username", required: true, "data-testid": "login-email" });
  const password = el("input", {
    type: "password", name: "password", autocomplete: "current-password", required: true, "data-testid": "login-password",
  });
  const submit = el("button", { type: "submit", "data-testid": "login-submit" }, "Log in");
  const status = el("div", { class: "form-status" });
  const form = el(
    "form",
    { class: "card login", "data-testid": "login-form" },
    el("h1", {}, "Log in"),
    el("label", {}, "Email", email),
    el("label", {}, "Password", password),
    submit,
    status,
  );
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    submit.disabled = true;
    clear(status);
    api.post("/api/auth/login", { body: { email: email.value.trim(), password: password.value }, allowUnauthorized: true })
      .then((user) => {
        ctx.setUser(user.email);
        ctx.navigate(next);
      })
      .catch((error: unknown) => {
        status.appendChild(errorBox(errorMessage(error), "login-error"));
        submit.disabled = false;
      });
  });
  root.appendChild(form);
  email.focus();
  return () => undefined;
}
