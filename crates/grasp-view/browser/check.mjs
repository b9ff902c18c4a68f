// Loads a grasp view page in Debian's headless Chromium (driven by playwright-core)
// and checks it against the report.json of the same run:
//   - no console error, no uncaught exception, no request outside the file;
//   - one action mark per action of the report;
//   - clicking an action mark shows its trigger, P, E and NE as the report has them;
//   - with --results: one Phase II block per action of the results;
// then saves a screenshot and prints, as JSON on stdout, the load times (navigation
// to the page's ready flag, in ms) and the time its script took, per load.
//
// node check.mjs --page view.html --report report.json --screenshot shot.png
//                [--results results.json] [--action N] [--repeat K]
// Exits 1 with a message on the first check that fails; 2 on bad arguments.
// The browser is $GRASP_CHROMIUM or /usr/bin/chromium (scripts/setup-browser installs it).
import { chromium } from 'playwright-core';
import { readFileSync, existsSync } from 'node:fs';
import { resolve } from 'node:path';
import { pathToFileURL } from 'node:url';

function args() {
  const a = {};
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || argv[i + 1] === undefined) {
      console.error(`bad argument ${argv[i]}: expected --name value pairs`);
      process.exit(2);
    }
    a[argv[i].slice(2)] = argv[i + 1];
  }
  for (const k of ['page', 'report', 'screenshot']) {
    if (!a[k]) { console.error(`--${k} is required`); process.exit(2); }
  }
  return a;
}

function fail(msg) {
  console.error('check failed: ' + msg);
  process.exit(1);
}

const atom = (a) => a.args ? `${a.predicate}(${a.args.join(', ')})` : `${a.predicate}(${a.subject}, ${a.object})`;
const same = (got, want) => got.length === want.length && got.every((x, i) => x === want[i]);

const opts = args();
const report = JSON.parse(readFileSync(opts.report, 'utf8'));
const results = opts.results ? JSON.parse(readFileSync(opts.results, 'utf8')) : null;
const exe = process.env.GRASP_CHROMIUM || '/usr/bin/chromium';
if (!existsSync(exe)) fail(`no browser at ${exe}: run scripts/setup-browser (apt-get install chromium)`);

const browser = await chromium.launch({
  executablePath: exe,
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
});
const problems = [];
const loads = [];
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  page.on('console', (m) => { if (m.type() === 'error') problems.push('console error: ' + m.text()); });
  page.on('pageerror', (e) => problems.push('uncaught: ' + e.message));
  page.on('request', (r) => {
    const u = r.url();
    if (!u.startsWith('file:') && !u.startsWith('data:')) problems.push('request outside the page: ' + u);
  });
  const url = pathToFileURL(resolve(opts.page)).href;
  const repeat = Math.max(1, Number(opts.repeat || 1));
  let inPage = 0;
  const scripts = [];
  for (let i = 0; i < repeat; i++) {
    const t0 = Date.now();
    await page.goto(url, { waitUntil: 'load' });
    await page.waitForFunction(() => window.graspView && window.graspView.ready, null, { timeout: 30000 });
    loads.push(Date.now() - t0);
    inPage = await page.evaluate(() => window.graspView.ms);
    scripts.push(Math.round(inPage));
  }
  if (problems.length) fail(problems.join('; '));

  const marks = page.locator('.action-mark');
  const n = await marks.count();
  if (n !== report.actions.length) fail(`${n} action marks on the page, ${report.actions.length} actions in the report`);
  if (n === 0) fail('the report has no action to click');
  const k = Math.min(n - 1, Number(opts.action || Math.floor(n / 2)));
  // Marks of a long stream overlap at the full view: zoom in with the wheel over the
  // mark (as a user would) until the click reaches it.
  for (let z = 0; ; z++) {
    try {
      await marks.nth(k).click({ trial: true, timeout: 1000 });
      break;
    } catch (e) {
      if (z === 12) fail(`action mark ${k + 1} cannot be clicked even zoomed in: ${e.message.split('\n')[0]}`);
      const b = await marks.nth(k).boundingBox();
      if (!b) fail(`action mark ${k + 1} has no box on the page`);
      await page.mouse.move(b.x + b.width / 2, b.y + b.height / 2);
      await page.mouse.wheel(0, -200);
      await page.waitForTimeout(50);
    }
  }
  await marks.nth(k).click();
  const want = report.actions[k];
  const texts = (sel) => page.locator(`#details ${sel} li:not(.none)`).allTextContents();
  const trig = (await page.locator('#details .trigger').textContent()) || '';
  if (trig !== atom(want.trigger)) fail(`action ${k + 1}: the page shows trigger ${trig}, the report ${atom(want.trigger)}`);
  for (const [sel, key, name] of [['.pre', 'pre', 'P'], ['.add', 'add', 'E'], ['.del', 'del', 'NE']]) {
    const got = await texts(sel);
    const exp = want[key].map(atom);
    if (!same(got, exp)) fail(`action ${k + 1}: the page shows ${name} = [${got.join(', ')}], the report [${exp.join(', ')}]`);
  }
  const schema = (await page.locator('#details a.schema-link').textContent()) || '';
  if (schema !== want.schema) fail(`action ${k + 1}: schema ${schema} on the page, ${want.schema} in the report`);
  if (results) {
    const blocks = await page.locator('#phase2 .run-action').count();
    if (blocks !== results.actions.length) fail(`${blocks} Phase II blocks, ${results.actions.length} actions in the results`);
  }
  if (problems.length) fail(problems.join('; '));
  await page.screenshot({ path: opts.screenshot, fullPage: true });
  const lanes = await page.evaluate(() => window.graspView.lanes);
  console.log(JSON.stringify({ marks: n, clicked: k, lanes, load_ms: loads, script_ms: scripts }));
} finally {
  await browser.close();
}
