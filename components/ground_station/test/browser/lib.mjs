// Helpers shared by the browser tests: check/until bookkeeping, Debian chromium through
// playwright-core, and a child process whose stdout is kept for matching.
import { spawn } from "node:child_process";
import { mkdirSync, mkdtempSync, rmSync, statSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, "../../web/package.json"));
const { chromium } = require("playwright-core");

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

export function artifactDir() {
  const dir = process.env.ARTIFACT_DIR || join(tmpdir(), "kestrel-ground-artifacts");
  mkdirSync(dir, { recursive: true });
  return dir;
}

let failures = 0;
const t0 = Date.now();
export function check(ok, what) {
  // Seconds since the start: shows where a slow run spent its time.
  console.log(`${ok ? "ok  " : "FAIL"} [${((Date.now() - t0) / 1000).toFixed(1)} s] ${what}`);
  if (!ok) failures++;
}
export function finish(name) {
  console.log(failures ? `${failures} check(s) failed` : `${name} passed`);
  process.exit(failures ? 1 : 0);
}

/// Polls `fn` every 200 ms until it returns something truthy; throws naming `what` on timeout.
export async function until(fn, timeoutMs, what) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeoutMs) throw new Error(`timed out: ${typeof what === "function" ? what() : what}`);
    await sleep(200);
  }
}

/// Spawns `argv` with stdout collected in `.stdout` (stderr goes to ours, prefixed by the log).
export function startProcess(argv, env = {}) {
  const child = spawn(argv[0], argv.slice(1), { stdio: ["ignore", "pipe", "inherit"], env: { ...process.env, ...env } });
  const proc = { child, stdout: "" };
  child.stdout.on("data", (d) => (proc.stdout += d.toString()));
  proc.exit = new Promise((resolve) => child.on("exit", (code, signal) => resolve({ code, signal })));
  /// Sends `signal`, waits up to `ms` for the exit and SIGKILLs on timeout; returns the exit or null.
  proc.stop = async (signal, ms) => {
    child.kill(signal);
    const exit = await Promise.race([proc.exit, sleep(ms).then(() => null)]);
    if (!exit) child.kill("SIGKILL");
    return exit;
  };
  return proc;
}

/// Headless Debian chromium with a fresh profile. WebGL needs SwiftShader without a GPU.
export async function launchBrowser() {
  const userDataDir = mkdtempSync(join(tmpdir(), "kestrel-chromium-"));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: "/usr/bin/chromium",
    headless: true,
    viewport: { width: 1280, height: 800 },
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--enable-unsafe-swiftshader"],
  });
  const page = context.pages()[0] ?? (await context.newPage());
  // Software WebGL on 2 cores shared with builds can hold the page's main thread for seconds:
  // Playwright's 30 s action timeout is not a statement about the page.
  page.setDefaultTimeout(120000);
  const pageErrors = [];
  page.on("pageerror", (e) => pageErrors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error" || m.type() === "log") console.log("  [page]", m.text()); });
  const close = async () => {
    await context.close();
    rmSync(userDataDir, { recursive: true, force: true });
  };
  return { page, pageErrors, close };
}

/// Waits for `kestrel ground` (a startProcess) to print its URL, then opens the page in a fresh
/// chromium and waits for its WebSocket. Returns { url, browser } (browser as launchBrowser's).
export async function openGroundStation(server, startTimeoutMs) {
  const url = await until(() => server.stdout.match(/serving (http:\/\/127\.0\.0\.1:\d+\/)/)?.[1], startTimeoutMs,
    "ground station start");
  console.log("ground station at", url);
  const browser = await launchBrowser();
  try {
    await browser.page.goto(url, { waitUntil: "load" });
    await until(async () => (await browser.page.textContent("#conn-status")) === "connected", 30000, "websocket connected");
  } catch (e) {
    await browser.close();
    throw e;
  }
  check(true, "page loaded and WebSocket connected");
  return { url, browser };
}

/// Records an exception thrown by a test body as a failed check.
export function failed(e) {
  check(false, String(e) + (e.cause ? ` (cause: ${e.cause})` : ""));
}

/// Integer shown in a counter element of the page.
export async function counter(page, selector) {
  return parseInt((await page.textContent(selector)) || "0", 10);
}

/// Saves a screenshot of `page` as the test artefact `path` and checks it holds a picture.
export async function screenshot(page, path) {
  await page.screenshot({ path });
  const bytes = statSync(path).size;
  check(bytes > 10000, `screenshot saved: ${path} (${bytes} bytes)`);
}

export function checkNoPageErrors(browser) {
  const errors = browser.pageErrors;
  check(errors.length === 0, `no page errors${errors.length ? ": " + errors.join("; ") : ""}`);
}

/// Stops a startProcess with SIGTERM and checks it exits 0 within `ms`.
export async function stopChecked(proc, what, ms) {
  const exit = await proc.stop("SIGTERM", ms);
  check(exit && exit.code === 0, `${what} stopped cleanly on SIGTERM (${JSON.stringify(exit)})`);
}
