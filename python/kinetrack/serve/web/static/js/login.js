// Sign-in page: says why the user is here (expired session, signed out) and why sign-in failed.
import { post } from "./api.js";
import { message } from "./ui.js";

const REASONS = {
  expired: ["info", "Your session has expired. Please sign in again."],
  signedout: ["ok", "You have signed out."],
};

const params = new URLSearchParams(location.search);
const msg = document.getElementById("msg");
const reason = REASONS[params.get("reason")];
if (reason) message(msg, reason[0], reason[1]);

// Only same-site paths under /app/ are followed after sign-in (no open redirect).
function nextPath() {
  const n = params.get("next") || "/app/";
  return n.startsWith("/app/") && !n.startsWith("//") ? n : "/app/";
}

document.getElementById("login").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const button = document.getElementById("submit");
  button.disabled = true;
  try {
    await post(
      "/auth/login",
      { username: document.getElementById("username").value.trim(), password: document.getElementById("password").value },
      { redirectOn401: false },
    );
    sessionStorage.setItem("kinetrack.signedIn", "1");
    location.replace(nextPath());
  } catch (err) {
    if (err.status === 401 || err.status === 403) message(msg, "error", "Wrong user name or password.");
    else if (err.status === 429) message(msg, "error", "Too many failed attempts. Wait a minute, then try again.");
    else message(msg, "error", `Sign-in failed: ${err.message}`);
    document.getElementById("password").select();
  } finally {
    button.disabled = false;
  }
});
