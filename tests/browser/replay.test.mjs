// Opens a replay page (bench-planners replay) in headless Chromium and checks it:
// it loads with no console errors, plays, scrubs to a time, puts the payload, hook and
// crane tip where the run's trace files put them, draws a screenshot that is not blank
// with the crane and the column at the pixels the page projects them to, and marks a
// collision where the trace index says it touched.
//
//   node tests/browser/replay.test.mjs RUN_DIR [SCREENSHOT.png]
//
// RUN_DIR holds traces/ and replay.html. Chromium: $CHROMIUM or /usr/bin/chromium.
import { readFileSync } from "node:fs";
import { join, resolve } from "node:path";
import { pathToFileURL } from "node:url";
import { chromium } from "playwright-core";
import { PNG } from "pngjs";

const [runDir, shotPath = join(runDir ?? ".", "replay-screenshot.png")] = process.argv.slice(2);
if (!runDir) {
  console.error("usage: node replay.test.mjs RUN_DIR [SCREENSHOT.png]");
  process.exit(2);
}
let failures = 0;
const check = (ok, what) => {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
};

// The trace files, read here, not through the page.
function csv(path) {
  const [head, ...lines] = readFileSync(path, "utf8").trim().split("\n");
  const cols = head.split(",");
  return lines.map((l) => {
    // No quoted fields in the columns read here but `detail`, which comes before the
    // numeric tail; split on commas outside quotes.
    const cells = [];
    let cur = "";
    let q = false;
    for (const ch of l) {
      if (ch === '"') q = !q;
      else if (ch === "," && !q) {
        cells.push(cur);
        cur = "";
      } else cur += ch;
    }
    cells.push(cur);
    return Object.fromEntries(cols.map((c, i) => [c, cells[i]]));
  });
}
const index = csv(join(runDir, "traces", "index.csv"));
const vec = (r, p) => [Number(r[`${p}_x_m`]), Number(r[`${p}_y_m`]), Number(r[`${p}_z_m`])];
const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
  ],
});
const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
const consoleErrors = [];
page.on("console", (m) => m.type() === "error" && consoleErrors.push(m.text()));
page.on("pageerror", (e) => consoleErrors.push(String(e)));
// Nothing may be fetched: the page carries everything.
const requests = [];
page.on("request", (r) => {
  if (!r.url().startsWith("file:") && !r.url().startsWith("blob:") && !r.url().startsWith("data:")) requests.push(r.url());
});
await page.goto(pathToFileURL(resolve(runDir, "replay.html")).href);
await page.waitForFunction(() => window.replay && window.replay.ready === true, null, { timeout: 60000 });
check(true, "the page loaded");

// Plays: time advances after a click on Play.
const t0 = await page.evaluate(() => window.replay.state().time);
await page.click("#play");
await page.waitForTimeout(700);
await page.click("#play");
const t1 = await page.evaluate(() => window.replay.state().time);
check(t1 > t0 + 0.1, `play advances the time (${t0.toFixed(2)} s -> ${t1.toFixed(2)} s)`);

// An episode that reached, preferably a planner's that planned a path.
const reached = index.filter((r) => r.reached === "1");
const pick = reached.find((r) => r.plan_file) || reached[0] || index[0];
const rows = csv(join(runDir, "traces", pick.trace_file));
const candidates = [0.45, 0.3, 0.6, 0.75, 0.15].map((f) => Math.floor(f * (rows.length - 1)));
let shown = null;
for (const i of candidates) {
  const row = rows[i];
  const st = await page.evaluate(
    ([s, e, p, t]) => {
      window.replay.select(s, e, p);
      return window.replay.seek(t);
    },
    [pick.scenario, Number(pick.episode), pick.planner, Number(row.time_s)],
  );
  if (st.objects.payload.visible && st.objects.column.visible) {
    shown = { st, row, i };
    break;
  }
}
check(shown !== null, `${pick.planner} episode ${pick.episode}: the payload and the crane column are in sight at one of the probed times`);
if (shown) {
  const { st, row } = shown;
  const rowT = Number(row.time_s);
  check(Math.abs(st.time - rowT) < 1e-6 && st.row === shown.i, `scrubbed to ${rowT} s, row ${shown.i}`);
  const dp = dist(st.objects.payload.world, vec(row, "payload"));
  check(dp < 2e-3, `payload drawn at the trace's position (${(dp * 1000).toFixed(2)} mm off)`);
  const dh = dist(st.objects.hook.world, vec(row, "hook"));
  check(dh < 2e-3, `hook drawn at the trace's position (${(dh * 1000).toFixed(2)} mm off)`);
  const links = Object.keys(row).filter((k) => /^rope\d+_x_m$/.test(k)).length;
  const ropeOff = Array.from({ length: links }, (_, k) => dist(st.objects.rope[k + 1], vec(row, `rope${k + 1}`)));
  check(
    links > 0 && st.objects.rope.length === links + 1 && Math.max(...ropeOff) < 2e-3,
    `the rope drawn through its ${links} links' traced ends (${(Math.max(...ropeOff) * 1000).toFixed(2)} mm off)`,
  );
  const dt = dist(st.objects.tip.world, vec(row, "tip"));
  check(dt < 0.01, `boom tip from the drawn joints at the trace's tip (${(dt * 1000).toFixed(2)} mm off)`);

  const png = PNG.sync.read(await page.screenshot({ path: shotPath }));
  const px = (x, y) => {
    const o = (Math.round(y) * png.width + Math.round(x)) * 4;
    return [png.data[o], png.data[o + 1], png.data[o + 2]];
  };
  // Not blank: many colours, and the 3D view's pixels vary.
  const colours = new Set();
  let sum = 0;
  let sum2 = 0;
  let n = 0;
  for (let y = 0; y < png.height; y += 3) {
    for (let x = 0; x < png.width; x += 3) {
      const [r, g, b] = px(x, y);
      colours.add((r >> 3) * 1024 + (g >> 3) * 32 + (b >> 3));
      const l = 0.3 * r + 0.59 * g + 0.11 * b;
      sum += l;
      sum2 += l * l;
      n++;
    }
  }
  const sd = Math.sqrt(sum2 / n - (sum / n) ** 2);
  check(colours.size > 200 && sd > 15, `the screenshot is not blank (${colours.size} colours, luminance sd ${sd.toFixed(1)})`);
  // A pixel probe: around each object's projected centre, the pixels change when the
  // page hides that object, and show its colour while it is drawn.
  const win = (img, at) => {
    const out = [];
    for (let dy = -2; dy <= 2; dy++) {
      for (let dx = -2; dx <= 2; dx++) {
        const o = (Math.round(at[1] + dy) * img.width + Math.round(at[0] + dx)) * 4;
        out.push([img.data[o], img.data[o + 1], img.data[o + 2]]);
      }
    }
    return out;
  };
  const probe = async (part, at, colour, name) => {
    const shownPx = win(png, at);
    await page.evaluate((p) => window.replay.setVisible(p, false), part);
    const hidden = PNG.sync.read(await page.screenshot());
    await page.evaluate((p) => window.replay.setVisible(p, true), part);
    const hiddenPx = win(hidden, at);
    let changed = 0;
    let coloured = 0;
    shownPx.forEach((c, i) => {
      const h = hiddenPx[i];
      if (Math.abs(c[0] - h[0]) + Math.abs(c[1] - h[1]) + Math.abs(c[2] - h[2]) > 30) changed++;
      if (colour(c)) coloured++;
    });
    check(changed >= 9 && coloured >= 9, `${name} is drawn at its projected pixel ${at.map(Math.round)}: ${changed}/25 pixels change when it is hidden, ${coloured}/25 have its colour`);
  };
  const timber = ([r, g, b]) => r > 120 && r > b + 50 && g > b + 25 && r >= g; // the column's tan
  const craneRed = ([r, g, b]) => r > 110 && r > 1.7 * g && r > 2 * b; // the crane's orange-red
  await probe("payload", st.objects.payload.pixel, timber, "the column (payload)");
  await probe("crane", st.objects.column.pixel, craneRed, "the crane");
}

// A collision, marked where the index says it touched.
const hit = index.find((r) => r.outcome === "collision" && r.contact_x_m !== "");
if (hit) {
  const st = await page.evaluate(
    ([s, e, p]) => {
      window.replay.select(s, e, p);
      return window.replay.seek(1e9);
    },
    [hit.scenario, Number(hit.episode), hit.planner],
  );
  const dm = st.marker ? dist(st.marker.world, vec(hit, "contact")) : Infinity;
  check(dm < 2e-3, `${hit.planner} episode ${hit.episode}: the collision (${hit.detail}) is marked where it touched (${(dm * 1000).toFixed(2)} mm off)`);
  if (st.marker && st.marker.visible) {
    const img = PNG.sync.read(await page.screenshot());
    const [x, y] = st.marker.pixel.map(Math.round);
    const o = (y * img.width + x) * 4;
    const [r, g, b] = [img.data[o], img.data[o + 1], img.data[o + 2]];
    check(r > 150 && g < 90 && b < 120, `the collision mark is drawn red at ${x},${y} (${r},${g},${b})`);
  } else {
    console.log("skip the collision mark is hidden behind something from this camera");
  }
  const before = await page.evaluate(() => window.replay.seek(window.replay.state().duration / 2).marker);
  check(before === null, "the collision mark is shown only once it has happened");
} else {
  console.log("skip no traced collision to mark");
}

check(requests.length === 0, `nothing fetched from the network (${requests.length} requests)`);
check(consoleErrors.length === 0, `no console errors${consoleErrors.length ? ": " + consoleErrors.join(" | ") : ""}`);
const pageErrors = await page.evaluate(() => window.replay.errors);
check(pageErrors.length === 0, `no uncaught errors in the page${pageErrors.length ? ": " + pageErrors.join(" | ") : ""}`);
await browser.close();
console.log(failures ? `browser test: ${failures} checks failed` : "browser test: all checks passed");
process.exit(failures ? 1 : 0);
