// Browser test: headless Debian chromium (playwright-core) against `kestrel ground --demo`.
// Checks the voxel counter grows, a path is drawn, a screenshot is saved, and goals sent from the
// form and by clicking the ground reach the server (/api/goals and its stdout).
import { spawn } from "node:child_process";
import { mkdtempSync, mkdirSync, rmSync, statSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, "../../web/package.json"));
const { chromium } = require("playwright-core");

const artifacts = process.env.ARTIFACT_DIR || join(tmpdir(), "kestrel-ground-artifacts");
mkdirSync(artifacts, { recursive: true });
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
let failures = 0;
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
}
async function until(fn, timeoutMs, what) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeoutMs) throw new Error(`timed out: ${typeof what === "function" ? what() : what}`);
    await sleep(200);
  }
}

// 1. The demo server on a free port.
const server = spawn(process.env.KESTREL_BIN, ["ground", "--demo", "--port", "0", "--bind", "127.0.0.1"], {
  stdio: ["ignore", "pipe", "inherit"],
});
let stdout = "";
server.stdout.on("data", (d) => (stdout += d.toString()));
const serverExit = new Promise((resolve) => server.on("exit", (code, signal) => resolve({ code, signal })));
const userDataDir = mkdtempSync(join(tmpdir(), "kestrel-chromium-"));
let context;
try {
  const url = await until(() => stdout.match(/serving (http:\/\/127\.0\.0\.1:\d+\/)/)?.[1], 15000, "server start");
  console.log("server at", url);

  // 2. Headless chromium with a fresh profile.
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: "/usr/bin/chromium",
    headless: true,
    viewport: { width: 1280, height: 800 },
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--enable-unsafe-swiftshader"],
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const consoleErrors = [];
  page.on("pageerror", (e) => consoleErrors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error" || m.type() === "log") console.log("  [page]", m.text()); });
  await page.goto(url, { waitUntil: "load" });
  await until(async () => (await page.textContent("#conn-status")) === "connected", 30000, "websocket connected");
  check(true, "page loaded and WebSocket connected");

  const count = async (sel) => parseInt((await page.textContent(sel)) || "0", 10);
  const v1 = await until(async () => (await count("#voxel-count")) || 0, 30000, "first voxels");
  await sleep(3000);
  const v2 = await count("#voxel-count");
  check(v2 > v1, `voxel count grows (${v1} -> ${v2})`);
  const pathPoints = await until(async () => await count("#path-points"), 30000, "path drawn");
  check(pathPoints >= 2, `smoothed path drawn (${pathPoints} points)`);
  const webgl = await page.evaluate(() => !!document.querySelector("#view canvas"));
  check(webgl, "WebGL canvas present (3D view rendering)");
  const healthRows = await page.locator("#health tbody tr").count();
  check(healthRows >= 1, `health table has ${healthRows} rows`);

  const shot = join(artifacts, "ground_demo.png");
  await page.screenshot({ path: shot });
  check(statSync(shot).size > 10000, `screenshot saved: ${shot} (${statSync(shot).size} bytes)`);

  // 3. Goal from the form.
  const goals = async () => (await (await fetch(url + "api/goals")).json());
  await page.fill("#goal-x", "3.5");
  await page.fill("#goal-y", "-4.25");
  await page.fill("#goal-z", "2");
  await page.click("#goal-send");
  const got = await until(async () => (await goals()).find((g) => g.x === 3.5 && g.y === -4.25 && g.z === 2), 30000,
    "form goal at /api/goals");
  check(!!got, "form goal received by the server (/api/goals)");
  await until(() => stdout.includes("goal received: x=3.500 y=-4.250 z=2.000"), 15000, "goal on server stdout");
  check(true, "form goal printed by the demo server");
  // The marker moves to the sent goal (the demo vehicle may already have reached it and flown on
  // by the time we look, so check the page's record of goal markers).
  await until(async () => page.evaluate(() => (window.kestrelGround.goalHistory || []).some(
    (g) => g.source === "ui" && g.p[0] === 3.5 && g.p[1] === -4.25 && g.p[2] === 2)), 30000, "goal marker");
  check(true, "goal marker shown at the sent goal");

  // 4. Goal by clicking the ground plane (view centre looks at the origin).
  if (webgl) {
    const before = (await goals()).length;
    const box = await page.locator("#view canvas").boundingBox();
    await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
    const after = await until(async () => { const g = await goals(); return g.length > before ? g : null; }, 30000,
      "clicked goal at /api/goals");
    const last = after[after.length - 1];
    check(Math.hypot(last.x, last.y) < 3 && last.z === 2, `clicked goal on the ground near the origin (${last.x.toFixed(2)}, ${last.y.toFixed(2)}, ${last.z})`);
  }
  await sleep(1000);
  await page.screenshot({ path: join(artifacts, "ground_demo_after_goals.png") });
  check(consoleErrors.length === 0, `no page errors${consoleErrors.length ? ": " + consoleErrors.join("; ") : ""}`);
} catch (e) {
  check(false, String(e) + (e.cause ? ` (cause: ${e.cause})` : ""));
} finally {
  if (context) await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
  server.kill("SIGTERM");
  const exit = await Promise.race([serverExit, sleep(8000).then(() => null)]);
  check(exit && exit.code === 0, `demo server stopped cleanly on SIGTERM (${JSON.stringify(exit)})`);
  if (!exit) server.kill("SIGKILL");
}
console.log(failures ? `${failures} check(s) failed` : "browser test passed");
process.exit(failures ? 1 : 0);
