// Drives a `zoo replay` page in Debian's headless Chromium (playwright-core, no browser download)
// for tests/replay.rs, and prints what it saw as one JSON line:
//
//   node viewer/test/page.mjs PAGE.html OUT_DIR FRAME EYE TARGET FOV [SHOT_FRAME]
//
// - OUT_DIR/silhouette.png: the page at FRAME from camera EYE -> TARGET (comma-separated
//   metres, FOV degrees), 480x360, controls hidden, plain (flat magenta background, no ground
//   or shadows) and the table hidden: what the test compares with zoo's own rasteriser;
// - OUT_DIR/page.png: the page as a user opens it (1000x760) at frame SHOT_FRAME (default 0),
//   for the docs;
// - openMs: from the goto call to the viewer's first frame, readyMs: the page's own clock from
//   navigation start to its first frame, shadowsMs: to its first frame with shadows; played: the frame the timeline reached
//   0.8 s after a click on play; episodes: the episode selector's entries and, for each one
//   chosen, the episode the viewer then shows and its summary line; errors: console errors and
//   uncaught exceptions.
import { chromium } from 'playwright-core';
import { mkdirSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import { mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';

const [page_, outDir, frame, eye, target, fov, shotFrame = '0'] = process.argv.slice(2);
const url = pathToFileURL(resolve(page_)).href;
mkdirSync(outDir, { recursive: true });
const errors = [];

// The flags this machine's Chromium needs (no sandbox as root, no GPU, no background network:
// outbound connections are refused here), and a fresh profile.
const browser = await chromium.launchPersistentContext(mkdtempSync(join(tmpdir(), 'zoo-chromium-')), {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: [
    '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  ],
  viewport: { width: 480, height: 360 },
  deviceScaleFactor: 1,
});
const watch = (p) => {
  p.on('console', (m) => { if (m.type() === 'error') errors.push(`console: ${m.text()}`); });
  p.on('pageerror', (e) => errors.push(`exception: ${e.message}`));
};
const ready = (p) => p.waitForFunction(() => window.zooReplay && window.zooReplay.ready, null, { timeout: 30000 });

// 1. The silhouette frame.
const a = await browser.newPage();
watch(a);
await a.setViewportSize({ width: 480, height: 360 });
await a.goto(`${url}?plain=1&hide=table&ui=0&frame=${frame}&eye=${eye}&target=${target}&fov=${fov}`);
await ready(a);
const shownFrame = await a.evaluate(() => window.zooReplay.state.frame);
await a.screenshot({ path: join(outDir, 'silhouette.png') });
await a.close();

// 2. The page as a user opens it: timing, play, episodes.
const b = await browser.newPage();
watch(b);
await b.setViewportSize({ width: 1000, height: 760 });
const t0 = Date.now();
await b.goto(url);
await ready(b);
const openMs = Date.now() - t0;
const readyMs = await b.evaluate(() => window.zooReplay.readyMs);
await b.waitForFunction(() => window.zooReplay.shadowsMs !== null);
const shadowsMs = await b.evaluate(() => window.zooReplay.shadowsMs);
await b.evaluate((k) => window.zooReplay.setFrame(k), Number(shotFrame));
await b.screenshot({ path: join(outDir, 'page.png') });
await b.evaluate(() => window.zooReplay.setFrame(0));
await b.click('#play');
await b.waitForTimeout(800);
const played = await b.evaluate(() => ({
  frame: window.zooReplay.state.frame,
  timeline: Number(document.getElementById('timeline').value),
  playing: window.zooReplay.state.playing,
}));
// Paused through the viewer, not a second click: a short episode may have played to its end
// within the 0.8 s (the viewer then stops by itself), and a click would start it again.
await b.evaluate(() => window.zooReplay.pause());
const options = await b.$$eval('#episode option', (os) => os.map((o) => o.textContent));
const switched = [];
for (let i = options.length - 1; i >= 0; i--) {
  await b.selectOption('#episode', String(i));
  switched.push(await b.evaluate(() => ({
    episode: window.zooReplay.state.episode,
    frame: window.zooReplay.state.frame,
    summary: document.getElementById('summary').textContent,
    max: Number(document.getElementById('timeline').max),
  })));
}
await b.close();
await browser.close();
console.log(JSON.stringify({ shownFrame, openMs, readyMs, shadowsMs, played, options, switched, errors }));
