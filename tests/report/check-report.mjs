// Opens an `edgevln report` page in Debian's headless Chromium with the network off and checks
// it the way a reader would see it:
//   node check-report.mjs REPORT.html SCREENSHOT.png RUN_DIR...
// - no console error, no page error, no request other than the file itself;
// - every figure of the runs' own files (summary over results*.jsonl, each episode's success,
//   NE and steps, latency*.json totals) equals the one the page shows (data-figure cells);
// - an empty run and a half-written run say so (data-note), a table sorts and filters, a map
//   enlarges;
// - the screenshot is not blank (pixels decoded in the browser itself).
// RUN_DIR arguments are the report's runs in order; "-" skips a run's figure checks.
import fs from 'node:fs';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [reportPath, screenshotPath, ...runDirs] = process.argv.slice(2);
if (!reportPath || !screenshotPath) {
  console.error('usage: node check-report.mjs REPORT.html SCREENSHOT.png RUN_DIR...');
  process.exit(2);
}
const failures = [];
const fail = (message) => failures.push(message);

// The run's figures from its files, computed here independently of the C++ code.
function expectedFigures(dir, key) {
  const figures = {};
  const files = fs.readdirSync(dir).filter((f) => /^results.*\.jsonl$/.test(f)).sort();
  const seen = new Map();
  for (const f of files) {
    const text = fs.readFileSync(path.join(dir, f), 'utf8');
    const complete = text.endsWith('\n') ? text : text.slice(0, text.lastIndexOf('\n') + 1);
    for (const line of complete.split('\n')) {
      if (!line.trim()) continue;
      const r = JSON.parse(line);
      if (!seen.has(r.episode_id)) seen.set(r.episode_id, r);
    }
  }
  const results = [...seen.values()];
  if (results.length > 0) {
    const mean = (f) => results.reduce((s, r) => s + Number(f(r)), 0) / results.length;
    figures[`${key}.episodes`] = results.length;
    figures[`${key}.sr`] = 100 * mean((r) => r.success);
    figures[`${key}.osr`] = 100 * mean((r) => r.os);
    figures[`${key}.spl`] = 100 * mean((r) => r.spl);
    // NE is -1 where the goal was unreachable; the mean leaves those out (docs/evaluation.md).
    const measured = results.filter((r) => r.ne >= 0);
    if (measured.length > 0) figures[`${key}.ne`] = measured.reduce((s, r) => s + r.ne, 0) / measured.length;
    figures[`${key}.tl`] = mean((r) => r.tl);
    figures[`${key}.ndtw`] = 100 * mean((r) => r.ndtw);
    figures[`${key}.collisions`] = mean((r) => r.collisions);
    figures[`${key}.steps`] = mean((r) => r.steps);
    for (const r of results) {
      const e = `${key}.episode.${r.episode_id}`;
      figures[`${e}.success`] = r.success ? 'yes' : 'no';
      figures[`${e}.ne`] = r.ne;
      figures[`${e}.steps`] = r.steps;
    }
  }
  const latency = fs.readdirSync(dir).filter((f) => /^latency.*\.json$/.test(f)).sort();
  for (const f of latency) {
    const j = JSON.parse(fs.readFileSync(path.join(dir, f), 'utf8'));
    for (const [category, m] of Object.entries(j.latency))
      if (m.steps > 0) figures[`${key}.latency.${f}.${category}.total_ms`] = m.total_ms;
  }
  return figures;
}

// The shown text equals the file's value rounded to as many decimals as the text has.
function sameFigure(expected, shown) {
  if (typeof expected === 'string') return expected === shown;
  const value = Number(shown);
  if (!Number.isFinite(value)) return false;
  const decimals = shown.includes('.') ? shown.length - shown.indexOf('.') - 1 : 0;
  return Math.abs(value - expected) <= 0.5 * 10 ** -decimals + 1e-9 * Math.abs(expected);
}

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu'],
});
try {
  const context = await browser.newContext({ offline: true, viewport: { width: 1400, height: 1000 } });
  const url = 'file://' + path.resolve(reportPath);
  await context.route('**/*', (route) => {
    if (route.request().url() === url) return route.continue();
    fail(`the page requested ${route.request().url()}`);
    return route.abort();
  });
  const page = await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') fail(`console error: ${m.text()}`); });
  page.on('pageerror', (e) => fail(`page error: ${e.message}`));
  await page.goto(url);
  await page.waitForSelector('body[data-ready="1"]', { state: 'attached', timeout: 15000 });

  const shown = Object.fromEntries(await page.$$eval('[data-figure]', (cells) =>
    cells.map((c) => [c.getAttribute('data-figure'), c.textContent.trim()])));
  let checked = 0;
  runDirs.forEach((dir, i) => {
    if (dir === '-') return;
    for (const [key, value] of Object.entries(expectedFigures(dir, `run${i + 1}`))) {
      ++checked;
      if (!(key in shown)) fail(`${key}: in the run's files (${value}), not in the page`);
      else if (!sameFigure(value, shown[key])) fail(`${key}: the files give ${value}, the page shows ${shown[key]}`);
    }
  });
  if (checked === 0) fail('no figure was checked');

  const notes = await page.$$eval('[data-note]', (n) => n.map((e) => e.textContent));
  const emptyRuns = runDirs.filter((d) => d !== '-' && fs.readdirSync(d).some((f) => /^run.*\.json$/.test(f)) &&
    !fs.readdirSync(d).some((f) => /^results.*\.jsonl$/.test(f)));
  if (emptyRuns.length > 0 && !notes.some((n) => n.includes('empty run'))) fail('an empty run is not said to be empty');
  runDirs.forEach((dir, i) => {
    if (dir === '-') return;
    const files = fs.readdirSync(dir);
    const expected = files.filter((f) => /^run.*\.json$/.test(f))
      .reduce((s, f) => s + (JSON.parse(fs.readFileSync(path.join(dir, f), 'utf8')).expected || 0), 0);
    const have = expectedFigures(dir, 'x')['x.episodes'] || 0;
    if (have > 0 && have < expected && !notes.some((n) => n.includes('half-written')))
      fail(`run${i + 1} holds ${have} of ${expected} episodes and the page does not say it is half-written`);
  });

  // Interactions: filter the first episode table to one id, sort by NE, enlarge a map.
  const table = await page.$('table.episodes');
  if (table) {
    const id = await table.$eval('tbody tr td', (td) => td.textContent.trim());
    const tableId = await table.getAttribute('id');
    await page.fill(`input[data-table="${tableId}"]`, `edgevln ${id}`);
    const visible = await table.$$eval('tbody tr', (rows) => rows.filter((r) => r.style.display !== 'none')
      .map((r) => r.cells[0].textContent.trim()));
    if (!visible.includes(id)) fail(`filtering for episode ${id} hid it`);
    await page.fill(`input[data-table="${tableId}"]`, 'no-such-episode-text');
    const none = await table.$$eval('tbody tr', (rows) => rows.filter((r) => r.style.display !== 'none').length);
    if (none !== 0) fail(`a filter no episode matches leaves ${none} rows`);
    await page.fill(`input[data-table="${tableId}"]`, '');
    await table.$eval('thead th:nth-child(6)', (th) => th.click());
    const ne = await table.$$eval('tbody tr', (rows) => rows.map((r) => Number(r.cells[5].textContent)));
    if (ne.some((v, k) => k > 0 && ne[k - 1] > v)) fail(`sorting by NE does not sort: ${ne.join(' ')}`);
  } else {
    fail('no episode table in the page');
  }
  const map = await page.$('figure.map img');
  if (map) {
    await map.click();
    if (!(await page.isVisible('#lightbox img'))) fail('clicking a map does not enlarge it');
    await page.click('#lightbox');
  }

  await page.screenshot({ path: screenshotPath, fullPage: false });
  const png = fs.readFileSync(screenshotPath).toString('base64');
  const pixels = await page.evaluate(async (data) => {
    const img = new Image();
    img.src = 'data:image/png;base64,' + data;
    await img.decode();
    const canvas = document.createElement('canvas');
    canvas.width = img.width;
    canvas.height = img.height;
    const g = canvas.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, img.width, img.height).data;
    const colours = new Set();
    let ink = 0;
    for (let k = 0; k < d.length; k += 4) {
      colours.add((d[k] << 16) | (d[k + 1] << 8) | d[k + 2]);
      if (d[k] + d[k + 1] + d[k + 2] < 600) ++ink;
    }
    return { colours: colours.size, ink: ink / (d.length / 4) };
  }, png);
  if (pixels.colours < 50 || pixels.ink < 0.05)
    fail(`the screenshot looks blank: ${pixels.colours} colours, ${(100 * pixels.ink).toFixed(1)} % ink`);
  console.log(`checked ${checked} figures; screenshot ${pixels.colours} colours, ${(100 * pixels.ink).toFixed(1)} % ink; ` +
    `${notes.length} notes`);
} catch (e) {
  fail(`the check stopped: ${e.message}`);
} finally {
  await browser.close();
}
if (failures.length > 0) {
  for (const f of failures) console.error('FAIL: ' + f);
  process.exit(1);
}
