// End-to-end test of the SceneRisk web app against a running `scenerisk serve`, in headless
// system Chromium through playwright-core. Env: BASE_URL, ADMIN_TOKEN, ARTIFACTS (screenshot dir).
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import os from 'node:os';

const BASE = process.env.BASE_URL ?? 'http://127.0.0.1:8080';
const ADMIN = process.env.ADMIN_TOKEN ?? 'e2e-admin-token';
const ART = process.env.ARTIFACTS ?? 'test-artifacts';
const here = path.dirname(new URL(import.meta.url).pathname);
fs.mkdirSync(ART, { recursive: true });
const results = {};
const log = (...a) => console.log('[e2e]', ...a);

async function api(method, url, body, type = 'application/json') {
  const res = await fetch(BASE + url, {
    method,
    headers: { Authorization: `Bearer ${ADMIN}`, ...(body ? { 'Content-Type': type } : {}) },
    body: body === undefined ? undefined : typeof body === 'string' ? body : JSON.stringify(body),
  });
  const text = await res.text();
  assert.ok(res.ok, `${method} ${url}: ${res.status} ${text}`);
  return JSON.parse(text);
}

// Campaign, clips and invite through the API.
const ownerNotes = 'Watch the car behind the ego in the target lane.';
const campaign = await api('POST', '/api/v1/campaigns', {
  name: 'e2e campaign', overlap: 3, gold_rate: 0, instructions: ownerNotes, model_file: '/models/default.srm?campaign=e2e',
});
const clips = fs.readFileSync(path.join(here, 'clips.jsonl'), 'utf8');
const imported = await api('POST', `/api/v1/campaigns/${campaign.id}/clips`, clips, 'application/x-ndjson');
assert.equal(imported.imported, clips.trim().split('\n').length);
const invite = await api('POST', `/api/v1/campaigns/${campaign.id}/invites`, {});
log('campaign', campaign.id, 'clips', imported.imported, 'invite', invite.url);

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
});
const context = await browser.newContext({ viewport: { width: 1000, height: 1100 } });
const page = await context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(String(e)));
page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
const shot = async (name) => page.screenshot({ path: path.join(ART, `${name}.png`), fullPage: true });

// Join by invite link.
await page.goto(new URL(invite.url).pathname.replace(/^/, BASE));
await page.getByLabel('Your name').fill('e2e-annotator');
await shot('01-join');
await page.keyboard.press('Enter');
await page.getByRole('heading', { name: 'How to rate' }).waitFor();
await page.locator('.example canvas').first().waitFor();
await page.locator('.owner-notes').filter({ hasText: ownerNotes }).waitFor();
await page.waitForTimeout(500);
await shot('02-instructions');
const stored = await page.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.annotator')));
assert.ok(stored.token, 'annotator token in localStorage');

// Time to interactive of the annotator page: navigation start → first clip playable and rateable.
const t0 = Date.now();
await page.goto(BASE + '/rate');
await page.locator('.clip-id').waitFor();
await page.locator('button.rate').first().waitFor();
results.tti_rate_ms = Date.now() - t0;
results.tti_rate_nav_ms = await page.evaluate(() => performance.now());
log('annotator page interactive after', results.tti_rate_ms, 'ms');

async function rateByKeyboard(key, { second, explains, shotName } = {}) {
  const clipId = (await page.locator('.clip-id').textContent()).replace('Clip ', '');
  await page.keyboard.press('Space');
  await page.keyboard.press('ArrowRight');
  await page.keyboard.press(key);
  await page.locator('button.rate.selected').waitFor();
  if (shotName) await shot(`${shotName}-blind`);
  await page.keyboard.press('Enter');
  await page.locator('.reveal .risk').filter({ hasText: 'Model risk' }).waitFor();
  if (second) await page.keyboard.press(second);
  if (explains) await page.keyboard.press(explains);
  if (shotName) await shot(`${shotName}-reveal`);
  return clipId;
}

const rated = [];
rated.push(await rateByKeyboard('4', { second: '5', explains: 'y', shotName: '03-rate1' }));
// No prediction is stored yet: the browser ran the campaign's model file.
await page.locator('.reveal .muted').filter({ hasText: 'computed in your browser by /models/default.srm?campaign=e2e' }).waitFor();
await page.locator('.submissions .saved').first().waitFor();
await page.keyboard.press('Enter');
await page.locator('.clip-id').filter({ hasNotText: rated[0] }).waitFor();
rated.push(await rateByKeyboard('2'));
await page.keyboard.press('Enter');
await page.locator('.clip-id').filter({ hasNotText: rated[1] }).waitFor();
rated.push(await rateByKeyboard('3'));
await page.locator('.submissions .saved').first().waitFor();
await page.keyboard.press('Enter');
log('rated online', rated);

// Offline: ratings are aborted; then an ack is lost (stored, but the client sees a failure).
// One route whose mode is switched, so no retry slips through between an unroute and a route.
let ratingsRoute = 'offline';
await page.route('**/api/v1/ratings', async (route) => {
  if (ratingsRoute === 'online') return route.continue();
  if (ratingsRoute === 'ack-lost') await route.fetch();
  return route.abort();
});
await page.locator('.clip-id').filter({ hasNotText: rated[2] }).waitFor();
rated.push(await rateByKeyboard('1'));
await page.locator('.submissions .pending').first().waitFor();
await page.locator('.outbox').filter({ hasText: 'waiting' }).waitFor();
await shot('04-offline-pending');
await page.keyboard.press('Enter');
await page.locator('.clip-id').filter({ hasNotText: rated[3] }).waitFor();
ratingsRoute = 'ack-lost';
rated.push(await rateByKeyboard('5'));
await page.waitForTimeout(800);
// Reload while offline: the queue lives in localStorage.
ratingsRoute = 'offline';
await page.reload();
await page.locator('.outbox').filter({ hasText: '2 rating(s) waiting' }).waitFor().catch(async (error) => {
  await shot('05-reloaded-offline-failed');
  const outbox = await page.locator('.outbox').textContent({ timeout: 1000 }).catch(() => 'no .outbox');
  log('after the reload: outbox', outbox, 'queue', await page.evaluate(() => localStorage.getItem('scenerisk.queue')));
  throw error;
});
await shot('05-reloaded-offline');
const queued = await page.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.queue')).length);
assert.equal(queued, 2, 'two submissions queued across the reload');
ratingsRoute = 'online';
await page.locator('.outbox').filter({ hasText: 'waiting' }).waitFor({ state: 'detached', timeout: 20000 }).catch(() => {});
await page.waitForFunction(() => JSON.parse(localStorage.getItem('scenerisk.queue') || '[]').length === 0, null, { timeout: 20000 });
await page.locator('.clip-id').waitFor({ timeout: 20000 });
await shot('06-back-online');
log('rated offline and flushed', rated.slice(3));

// Every rating arrived exactly once.
const ratings = await api('GET', `/api/v1/campaigns/${campaign.id}/ratings`);
const blind = ratings.filter((r) => r.phase === 'blind');
const revealed = ratings.filter((r) => r.phase === 'revealed');
assert.deepEqual([...blind.map((r) => r.clip_id)].sort(), [...rated].sort(), 'one blind rating per rated clip');
assert.equal(new Set(ratings.map((r) => r.submission_id)).size, ratings.length, 'unique submission ids');
assert.equal(revealed.length, 1, 'one revealed rating');
assert.equal(revealed[0].value, 2);
assert.equal(revealed[0].explains_risk, true);
assert.equal(revealed[0].prediction_visible, true);
assert.deepEqual(blind.map((r) => r.value).sort(), [1, -1, 0, -2, 2].sort(), 'values of keys 4,2,3,1,5');
results.ratings = ratings.length;
log('server has', ratings.length, 'ratings, each exactly once');

// Model predictions for every clip (made-up risks, as `scenerisk predict` would post them), so the
// dashboard can draw the model-vs-crowd ROC; the expected AUC and accuracy are computed here.
const clipIds = clips.trim().split('\n').map((l) => JSON.parse(l).clip_id);
const predictions = clipIds.map((id, k) => JSON.stringify({ clip_id: id, risk: ((k * 37 + 11) % 100) / 100 })).join('\n');
await api('POST', `/api/v1/campaigns/${campaign.id}/predictions`, predictions, 'application/x-ndjson');
const compared = (await api('GET', `/api/v1/campaigns/${campaign.id}/aggregates`))
  .filter((a) => a.label !== null && a.model_risk !== null);
const pos = compared.filter((a) => a.label === 1), neg = compared.filter((a) => a.label === 0);
assert.ok(pos.length > 0 && neg.length > 0, 'the ratings give risky and safe crowd labels');
const wins = pos.reduce((w, p) => w + neg.reduce((v, n) => v + (p.model_risk > n.model_risk ? 1 : p.model_risk === n.model_risk ? 0.5 : 0), 0), 0);
const expectedAuc = wins / (pos.length * neg.length);
const expectedAcc = compared.filter((a) => (a.model_risk >= 0.5 ? 1 : 0) === a.label).length / compared.length;
results.model_vs_crowd = { clips: compared.length, auc: expectedAuc, accuracy: expectedAcc };

// The admin dashboard shows them.
await page.goto(BASE + '/admin');
await page.getByLabel('Admin token', { exact: true }).fill(ADMIN);
await page.keyboard.press('Enter');
await page.getByTestId('rating-count').filter({ hasText: `${ratings.length} ratings stored` }).waitFor();
await page.getByRole('option', { name: /e2e campaign/ }).waitFor({ state: 'attached' });
await page.waitForTimeout(300);
const roc = page.getByTestId('roc-auc');
await roc.filter({ hasText: `ROC AUC ${expectedAuc.toFixed(3)}` }).waitFor({ timeout: 5000 });
assert.ok((await roc.textContent()).includes(`accuracy at 0.5: ${expectedAcc.toFixed(3)} · ${compared.length} clips`), await roc.textContent());
const rocPoints = (await page.getByTestId('roc-curve').getAttribute('points')).trim().split(/\s+/);
assert.equal(rocPoints.length, new Set(compared.map((a) => a.model_risk)).size + 1, 'one ROC point per distinct risk, plus (0, 0)');
await page.getByTestId('roc-curve').scrollIntoViewIfNeeded();
await shot('07-admin');
const download = page.waitForEvent('download');
await page.getByRole('button', { name: 'Download ratings as CSV' }).click();
const csv = fs.readFileSync(await (await download).path(), 'utf8');
assert.equal(csv.trim().split('\n').length, ratings.length + 1, 'csv export has every rating');

// Demo: the model in the browser, what-if drag.
const t1 = Date.now();
await page.goto(BASE + '/demo');
await page.getByTestId('ms').filter({ hasText: 'ms' }).waitFor();
results.tti_demo_ms = Date.now() - t1;
const riskBefore = await page.getByTestId('risk').textContent();
results.demo_inference_ms = parseFloat(await page.getByTestId('ms').textContent());
await page.getByLabel('Frame', { exact: true }).fill('0');
await shot('08-demo');
const sample = JSON.parse(fs.readFileSync(path.join(here, '../../public/clips/samples.jsonl'), 'utf8').split('\n')[0]);
const f0 = sample.frames[0];
const ego = f0.objects.find((o) => o.id === sample.ego_id);
const other = f0.objects.filter((o) => o.id !== sample.ego_id && Math.abs(o.x - ego.x) < 30)
  .sort((a, b) => Math.abs(a.x - ego.x) - Math.abs(b.x - ego.x))[0];
const top = Math.max(...sample.lanes.map((l) => l.y_center_m)) + sample.lane_width_m / 2;
const box = await page.locator('.player canvas').boundingBox();
const k = box.width / 800;
const px = box.x + (other.x - ego.x + 40) * 10 * k, py = box.y + (14 + (top - other.y) * 10) * k;
const targetX = box.x + 400 * k + 5.5 * 10 * k, targetY = box.y + (14 + (top - ego.y) * 10) * k;
await page.mouse.move(px, py);
await page.mouse.down();
await page.mouse.move((px + targetX) / 2, (py + targetY) / 2, { steps: 4 });
await page.mouse.move(targetX, targetY, { steps: 4 });
await page.mouse.up();
await page.waitForTimeout(500);
const riskAfter = await page.getByTestId('risk').textContent();
results.demo_whatif = { vehicle: other.id, riskBefore, riskAfter };
await shot('09-demo-whatif');
log('what-if', results.demo_whatif);

// Keyboard what-if: reset, focus the view, select the same vehicle with n, move it with the arrows
// (its whole trajectory: one frame of 36 barely moves the model) to about 3 m ahead of the ego;
// the position readout follows and the model re-scores.
await page.getByRole('button', { name: 'Reset the clip' }).click();
await page.getByLabel('Frame', { exact: true }).fill('0');
await page.getByTestId('risk').filter({ hasText: riskBefore }).waitFor();
await page.getByLabel('shift its whole trajectory').check();
const canvas = page.locator('.player canvas');
await canvas.focus();
for (let i = 0; i < 40; i++) {
  if ((await page.getByTestId('selection').textContent()).startsWith(`Selected ${other.id}:`)) break;
  await page.keyboard.press('n');
}
assert.ok((await page.getByTestId('selection').textContent()).startsWith(`Selected ${other.id}:`), 'n reaches the vehicle');
const frameBefore = await page.locator('.frame-no').textContent();
const steps = (d) => Math.round(d / 0.5);
const nx = steps(ego.x + 3 - other.x), ny = steps(ego.y - other.y);
for (let i = 0; i < Math.abs(nx); i++) await page.keyboard.press(nx > 0 ? 'ArrowRight' : 'ArrowLeft');
for (let i = 0; i < Math.abs(ny); i++) await page.keyboard.press(ny > 0 ? 'ArrowUp' : 'ArrowDown');
const readout = await page.getByTestId('selection').textContent();
const [, kx, ky] = readout.match(/x (-?[\d.]+) m, y (-?[\d.]+) m/).map(Number);
assert.ok(Math.abs(kx - (other.x + nx * 0.5)) < 0.051 && Math.abs(ky - (other.y + ny * 0.5)) < 0.051, readout);
assert.equal(await page.locator('.frame-no').textContent(), frameBefore, 'arrows moved the vehicle, not the frame');
await page.waitForFunction((before) => document.querySelector('[data-testid=risk]').textContent !== before, riskBefore, { timeout: 5000 });
const riskKeys = await page.getByTestId('risk').textContent();
results.demo_keyboard = { vehicle: other.id, presses: Math.abs(nx) + Math.abs(ny), riskBefore, riskAfter: riskKeys, readout };
await shot('10-demo-keyboard');
log('keyboard what-if', results.demo_keyboard);

// Calibration page: load a frame (a screenshot as PNG), click four road points, type their ground
// points; the TOML must equal what `scenerisk calibrate` writes for the same points.
await page.goto(BASE + '/calibrate');
const frame = await page.screenshot({ clip: { x: 0, y: 0, width: 640, height: 360 } });
await page.getByLabel('Load a frame image').setInputFiles({ name: 'frame.png', mimeType: 'image/png', buffer: frame });
await page.getByTestId('calibrate-message').filter({ hasText: 'Click the four' }).waitFor();
const cal = await page.locator('canvas.calibrate').boundingBox();
const clicks = [[100, 300], [540, 300], [400, 150], [240, 150]];
const grounds = [[5, 2], [5, -2], [20, -2], [20, 2]];
for (const [u, v] of clicks) await page.mouse.click(cal.x + u, cal.y + v);
const cell = (i, name) => page.getByLabel(`Point ${i + 1} ${name}`, { exact: true });
const imagePoints = [];
for (const [i, [u, v]] of clicks.entries()) {
  const got = [Number(await cell(i, 'u (px)').inputValue()), Number(await cell(i, 'v (px)').inputValue())];
  assert.ok(Math.abs(got[0] - u) <= 2 && Math.abs(got[1] - v) <= 2, `point ${i + 1} clicked at ${u},${v}, stored ${got}`);
  imagePoints.push(...got);
  await cell(i, 'X forward (m)').fill(String(grounds[i][0]));
  await cell(i, 'Y left (m)').fill(String(grounds[i][1]));
}
await page.getByRole('button', { name: 'Compute the homography' }).click();
await page.getByTestId('toml').filter({ hasText: 'model = "homography"' }).waitFor();
const pageToml = await page.getByTestId('toml').textContent();
await shot('11-calibrate');
const camFile = path.join(fs.mkdtempSync(path.join(os.tmpdir(), 'cal-')), 'cam.toml');
execFileSync(process.env.SCENERISK_BIN, ['calibrate', '--image-points', imagePoints.join(','),
  '--ground-points', grounds.flat().join(','), '--out', camFile]);
assert.equal(pageToml, fs.readFileSync(camFile, 'utf8'), 'the page writes the CLI\'s camera TOML');
results.calibration = { image_points: imagePoints, toml_bytes: pageToml.length };
log('calibration TOML matches scenerisk calibrate');

assert.deepEqual(errors.filter((e) => !e.includes('net::ERR_FAILED') && !e.includes('Failed to load resource')), [], 'no page errors');
fs.writeFileSync(path.join(ART, 'e2e-results.json'), JSON.stringify(results, null, 2));
log('results', JSON.stringify(results));
await browser.close();
log('PASS');
