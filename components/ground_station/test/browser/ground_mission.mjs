// Browser test against a live mission: `kestrel launch` runs sim_camera -> stereo_depth ->
// stereo_odometry -> octomap_mapper -> dstar_planner over DDS ($MISSION_LAUNCH), `kestrel ground`
// joins as a plain subscriber, and headless Debian chromium (playwright-core) watches the map grow,
// clicks a goal on the ground, and sees the planner take it and its path come back and be drawn.
import { join } from "node:path";
import { artifactDir, check, checkNoPageErrors, counter, failed, finish, openGroundStation, screenshot, sleep, startProcess,
  stopChecked, until } from "./lib.mjs";

const bin = process.env.KESTREL_BIN;
const artifacts = artifactDir();
const mission = startProcess([bin, "launch", process.env.MISSION_LAUNCH]);
const ground = startProcess([bin, "ground", "--port", "0", "--bind", "127.0.0.1"]);
let browser;
try {
  ({ browser } = await openGroundStation(ground, 20000));
  const { page } = browser;

  // 1. The mission's map reaches the page and keeps growing; so does the odometry trail.
  // The first frame waits for the pipeline's processes to start and discover each other.
  const v1 = await until(async () => (await counter(page, "#voxel-count")) || 0, 120000, "first voxels from the mapper");
  const t1 = await counter(page, "#traj-points");
  const v2 = await until(async () => { const v = await counter(page, "#voxel-count"); return v > v1 ? v : 0; }, 60000,
    () => `voxel count to grow past ${v1}`);
  check(v2 > v1, `voxel count grows while the mission runs (${v1} -> ${v2})`);
  const t2 = await until(async () => { const t = await counter(page, "#traj-points"); return t > t1 ? t : 0; }, 30000,
    "odometry trajectory to grow");
  check(t2 > t1, `vehicle trajectory grows (${t1} -> ${t2} points)`);
  const rows = await until(async () => { const n = await page.locator("#health tbody tr").count(); return n >= 5 ? n : 0; },
    30000, "a health row for each of the five components");
  check(rows >= 5, `health table lists the pipeline (${rows} rows)`);

  // 2. A goal by clicking the ground at the view centre (the default view looks at the origin).
  const webgl = await page.evaluate(() => !!document.querySelector("#view canvas"));
  check(webgl, "WebGL canvas present (3D view rendering)");
  if (!webgl) throw new Error("no WebGL canvas: cannot click a goal");
  await page.fill("#goal-z", "2");
  const box = await page.locator("#view canvas").boundingBox();
  await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
  const published = await until(() => ground.stdout.match(
    /goal published on \/goal_pose: x=(-?[\d.]+) y=(-?[\d.]+) z=(-?[\d.]+)/), 20000, "goal published on /goal_pose");
  const clicked = published.slice(1, 4).map(Number);
  check(Math.hypot(clicked[0], clicked[1]) < 3 && clicked[2] === 2,
    `clicked goal on the ground near the origin, published on /goal_pose (${clicked.join(", ")})`);

  // 3. The planner (another process) took that goal: its status carries it back, with a path.
  // Its goal may be snapped to free space, at most snap_radius (2 m) away.
  const planner = await until(() => page.evaluate((g) => {
    const st = window.kestrelGround.planner;
    if (!st || !Array.isArray(st.goal)) return null;
    const d = Math.hypot(st.goal[0] - g[0], st.goal[1] - g[1], st.goal[2] - g[2]);
    return d < 2.01 && st.state !== "no_goal" ? { ...st, d } : null;
  }, clicked), 60000, "planner status with the clicked goal");
  check(true, `planner received the clicked goal (${planner.state}, its goal ${planner.d.toFixed(2)} m from the click)`);
  const drawn = await until(() => page.evaluate((g) => {
    const s = window.kestrelGround;
    if (s.pathPoints < 2 || !s.pathEnd) return null;
    const d = Math.hypot(s.pathEnd[0] - g[0], s.pathEnd[1] - g[1], s.pathEnd[2] - g[2]);
    return d < 2.01 ? { points: s.pathPoints, raw: s.rawPathPoints, d } : null;
  }, planner.goal), 60000, "a path to the goal drawn");
  check(drawn.points >= 2 && drawn.raw >= 2,
    `path drawn: ${drawn.points} smoothed / ${drawn.raw} raw points, ending ${drawn.d.toFixed(2)} m from the planner's goal`);
  await sleep(1500); // let the on-demand renderer draw the newest path before the picture
  await screenshot(page, join(artifacts, "ground_mission.png"));
  checkNoPageErrors(browser);
} catch (e) {
  failed(e);
} finally {
  if (browser) await browser.close();
  await stopChecked(ground, "ground station", 8000);
  await stopChecked(mission, "mission launch", 20000);
}
finish("mission browser test");
