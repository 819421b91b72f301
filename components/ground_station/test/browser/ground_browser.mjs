// Browser test: headless Debian chromium (playwright-core) against `kestrel ground --demo`.
// Checks the voxel counter grows, a path is drawn, a screenshot is saved, and goals sent from the
// form and by clicking the ground reach the server (/api/goals and its stdout).
import { join } from "node:path";
import { artifactDir, check, checkNoPageErrors, counter, failed, finish, openGroundStation, screenshot, sleep, startProcess,
  stopChecked, until } from "./lib.mjs";

const artifacts = artifactDir();
// 1. The demo server on a free port.
const server = startProcess([process.env.KESTREL_BIN, "ground", "--demo", "--port", "0", "--bind", "127.0.0.1"]);
let browser;
try {
  // 2. Headless chromium with a fresh profile.
  let url;
  ({ url, browser } = await openGroundStation(server, 15000));
  const { page } = browser;

  const v1 = await until(async () => (await counter(page, "#voxel-count")) || 0, 30000, "first voxels");
  await sleep(3000);
  const v2 = await counter(page, "#voxel-count");
  check(v2 > v1, `voxel count grows (${v1} -> ${v2})`);
  const pathPoints = await until(async () => await counter(page, "#path-points"), 30000, "path drawn");
  check(pathPoints >= 2, `smoothed path drawn (${pathPoints} points)`);
  const webgl = await page.evaluate(() => !!document.querySelector("#view canvas"));
  check(webgl, "WebGL canvas present (3D view rendering)");
  const healthRows = await page.locator("#health tbody tr").count();
  check(healthRows >= 1, `health table has ${healthRows} rows`);

  await screenshot(page, join(artifacts, "ground_demo.png"));

  // 3. Goal from the form.
  const goals = async () => (await (await fetch(url + "api/goals")).json());
  await page.fill("#goal-x", "3.5");
  await page.fill("#goal-y", "-4.25");
  await page.fill("#goal-z", "2");
  await page.click("#goal-send", { noWaitAfter: true }); // the form submit never navigates
  const got = await until(async () => (await goals()).find((g) => g.x === 3.5 && g.y === -4.25 && g.z === 2), 30000,
    "form goal at /api/goals");
  check(!!got, "form goal received by the server (/api/goals)");
  await until(() => server.stdout.includes("goal received: x=3.500 y=-4.250 z=2.000"), 15000, "goal on server stdout");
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
  await screenshot(page, join(artifacts, "ground_demo_after_goals.png"));
  checkNoPageErrors(browser);
} catch (e) {
  failed(e);
} finally {
  if (browser) await browser.close();
  await stopChecked(server, "demo server", 8000);
}
finish("browser test");
