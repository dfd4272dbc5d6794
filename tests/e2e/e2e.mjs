// End-to-end test of the SceneRisk web app against a running `scenerisk serve`, in headless
// system Chromium through playwright-core. Env: BASE_URL, ADMIN_TOKEN, ARTIFACTS (screenshot dir).
import { ADMIN, ART, BASE, api, launch } from './common.mjs';
import fs from 'node:fs';
import path from 'node:path';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import os from 'node:os';

const here = path.dirname(new URL(import.meta.url).pathname);
const results = {};
const log = (...a) => console.log('[e2e]', ...a);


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

const browser = await launch();
const context = await browser.newContext({ viewport: { width: 1000, height: 1100 } });
const page = await context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(String(e)));
page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
// The pages run under the server's Content-Security-Policy: a violation is a page error.
const reportViolations = () => document.addEventListener('securitypolicyviolation',
  (e) => console.error(`CSP violation: ${e.violatedDirective} blocked ${e.blockedURI}`));
await page.addInitScript(reportViolations);
const shot = async (name) => page.screenshot({ path: path.join(ART, `${name}.png`), fullPage: true });
// Every prediction request the rating page makes, with its status, in order.
const predictionAsks = [];
page.on('response', (r) => { if (r.url().includes('/prediction')) predictionAsks.push(r.status()); });
const title = async (want) => page.waitForFunction((t) => document.title === t, want, { timeout: 5000 })
  .catch(async () => assert.fail(`title ${JSON.stringify(await page.title())}, want ${JSON.stringify(want)}`));

// An unknown path says so; a bad invite link is refused on load, before any form.
const notFound = await page.goto(BASE + '/no/such/page');
assert.equal(notFound.status(), 404, 'a path that is no page is a 404');
const csp = notFound.headers()['content-security-policy'] ?? '';
assert.match(csp, /'wasm-unsafe-eval'/, `the app is served under the CSP: ${csp}`);
assert.equal(notFound.headers()['x-frame-options'], 'DENY');
await page.getByRole('heading', { name: 'Page not found' }).waitFor();
await title('Page not found · SceneRisk');
await page.goto(BASE + '/join/not-a-real-invite');
await page.getByTestId('invite-refused').filter({ hasText: 'not known to the server' }).waitFor();
assert.equal(await page.getByLabel('Your name').count(), 0, 'no join form for a refused invite');
await title('Join a campaign · SceneRisk');

// Join by invite link.
await page.goto(new URL(invite.url).pathname.replace(/^/, BASE));
await page.getByTestId('invite-valid').filter({ hasText: 'e2e campaign' }).waitFor();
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
await title('How to rate · SceneRisk');
// "Start rating" comes before the example players' controls in the tab order.
await page.locator('body').focus();
let tabs = 0;
for (; tabs < 12; tabs++) {
  if (await page.evaluate(() => document.activeElement?.textContent === 'Start rating')) break;
  await page.keyboard.press('Tab');
}
assert.ok(tabs <= 6, `"Start rating" after ${tabs} Tab presses`);
results.tabs_to_start_rating = tabs;

// Time to interactive of the annotator page: navigation start → first clip playable and rateable.
const t0 = Date.now();
await page.goto(BASE + '/rate');
await page.locator('.clip-id').waitFor();
await page.locator('button.rate').first().waitFor();
results.tti_rate_ms = Date.now() - t0;
results.tti_rate_nav_ms = await page.evaluate(() => performance.now());
await title('Rate clips · SceneRisk');
log('annotator page interactive after', results.tti_rate_ms, 'ms');

// Rates the clip on screen: pauses it and steps a frame (so the next clip must start playing
// from frame 1 again), chooses by key (or, with `click`, by clicking the button, which keeps
// the focus: Enter must still submit), Enter.
async function rateByKeyboard(key, { second, explains, shotName, click } = {}) {
  const clipId = (await page.locator('.clip-id').textContent()).replace('Clip ', '');
  await page.getByTestId('play-state').filter({ hasText: 'playing' }).waitFor({ timeout: 3000 });
  assert.match(await page.locator('.frame-no').textContent(), /^\d+\/36$/);
  await page.keyboard.press('Space');
  await page.getByTestId('play-state').filter({ hasText: 'paused' }).waitFor();
  await page.keyboard.press('ArrowRight');
  if (click) await page.locator(`.scale button.rate[data-value="${Number(key) - 3}"]`).click();
  else await page.keyboard.press(key);
  await page.locator('button.rate.selected').waitFor();
  if (shotName) await shot(`${shotName}-blind`);
  await page.keyboard.press('Enter');
  await page.getByTestId('model-risk').filter({ hasText: 'The model thinks' }).waitFor();
  if (second) await page.keyboard.press(second);
  if (explains) await page.keyboard.press(explains);
  if (shotName) await shot(`${shotName}-reveal`);
  return clipId;
}

const rated = [];
rated.push(await rateByKeyboard('4', { second: '5', explains: 'y', shotName: '03-rate1' }));
// The reveal in plain words: the model's risk, the annotator's own rating beside it, the vehicle
// it looked at (the ringed one the question asks about); the numbers behind "Details".
await page.getByTestId('own-rating').filter({ hasText: 'Your rating: +1 risky' }).waitFor();
assert.match(await page.getByTestId('model-risk').textContent(), /^The model thinks this lane change was (risky|safe): \d+ % risk\.$/);
const lookedAt = (await page.getByTestId('looked-at').textContent()).match(/^It looked mostly at the ringed (car|truck|motorcycle|vehicle) \((\S+)\)\.$/);
assert.ok(lookedAt, await page.getByTestId('looked-at').textContent());
assert.ok((await page.getByTestId('explains').textContent()).includes(`Does the ringed vehicle (${lookedAt[2]}) explain the risk?`));
assert.equal(await page.getByTestId('legend').isVisible(), false, 'the α/β legend waits behind Details');
await page.getByText('Details', { exact: true }).click();
await page.getByTestId('legend').filter({ hasText: 'the same in every frame' }).waitFor();
assert.match(await page.getByTestId('attention-readout').textContent(), /^Frame \d+ \(β \d\.\d{3}\)/);
// No prediction is stored yet: the browser ran the campaign's model file, and the server was
// not asked (the page knows from `next` that it has none: no 404 in the console).
await page.getByTestId('engine').filter({ hasText: 'computed in your browser by /models/default.srm?campaign=e2e' }).waitFor();
assert.deepEqual(predictionAsks, [], 'no prediction request for a clip without a stored prediction');
await shot('03-rate1-details');
await page.locator('.submissions .saved').first().waitFor();
await page.locator('.submissions li[data-phase=answer].saved').waitFor();
await page.keyboard.press('Enter');
await page.locator('.clip-id').filter({ hasNotText: rated[0] }).waitFor();
// Chosen by a click (the button keeps the focus), Enter submits; answered "no" with no second
// rating: the answer is kept on its own.
rated.push(await rateByKeyboard('2', { click: true }));
await page.getByRole('button', { name: 'No, it does not explain the risk (key n)' }).click();
await page.locator('.submissions li[data-phase=answer].saved').waitFor();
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
assert.equal(revealed[0].prediction_visible, true);
// The answers ride on the blind rows in the export, with or without a second rating.
const answerOf = (clip) => blind.find((r) => r.clip_id === clip).explains_risk;
assert.deepEqual([answerOf(rated[0]), answerOf(rated[1]), answerOf(rated[2])], [true, false, null], 'answers y, n (no second rating), none');
assert.ok(blind.every((r) => Number.isInteger(r.watched_ms) && r.watched_ms >= 0), 'the watched time is kept');
assert.deepEqual(blind.map((r) => r.value).sort(), [1, -1, 0, -2, 2].sort(), 'values of keys 4,2,3,1,5');
assert.ok(!predictionAsks.includes(403), `no prediction asked before its rating was stored: ${predictionAsks}`);
results.prediction_requests = predictionAsks.length;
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

// The admin dashboard: a wrong token is refused and never kept; a stored one the server refuses
// is forgotten; the right one opens the campaign list, then the campaign last used.
await page.goto(BASE + '/admin');
await title('Campaign dashboard · SceneRisk');
await page.getByLabel('Admin token', { exact: true }).fill('not-the-admin-token');
await page.keyboard.press('Enter');
await page.getByTestId('token-error').filter({ hasText: 'refused this token' }).waitFor();
assert.equal(await page.evaluate(() => localStorage.getItem('scenerisk.admin_token')), null, 'a refused token is not kept');
assert.equal(await page.getByLabel('New campaign name').count(), 0, 'no campaign form while signed out');
assert.equal(await page.getByLabel('Admin token', { exact: true }).inputValue(), '', 'the refused token is cleared');
await page.evaluate(() => localStorage.setItem('scenerisk.admin_token', 'stale-token'));
await page.reload();
await page.getByTestId('token-error').filter({ hasText: 'refused the stored token' }).waitFor();
assert.equal(await page.evaluate(() => localStorage.getItem('scenerisk.admin_token')), null, 'a stale token is forgotten');
await page.getByLabel('Admin token', { exact: true }).fill(ADMIN);
await page.keyboard.press('Enter');
await page.getByTestId('choose-campaign').waitFor();
assert.equal(await page.getByTestId('rating-count').count(), 0, 'no campaign opened unasked');
await page.getByLabel('Campaign', { exact: true }).selectOption({ label: `#${campaign.id} e2e campaign (overlap 3)` });
await page.getByTestId('rating-count').filter({ hasText: `${ratings.length} ratings stored` }).waitFor();
await page.reload();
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

// Revoking from the dashboard: an annotator who joined (locked out at once), then the invite link
// (listed with its joins; it admits nobody afterwards).
const extra = await api('POST', '/api/v1/join', { invite_token: invite.invite_token, name: 'e2e-extra' });
await page.getByRole('button', { name: 'Refresh the reports' }).click();
const extraRow = page.getByTestId('annotators').locator('tr', { hasText: `e2e-extra (#${extra.annotator_id})` });
await extraRow.getByRole('button', { name: `Revoke annotator ${extra.annotator_id}` }).click();
await extraRow.filter({ hasText: 'revoked' }).waitFor();
const locked = await fetch(BASE + '/api/v1/me', { headers: { Authorization: `Bearer ${extra.token}` } });
assert.equal(locked.status, 401, 'a revoked annotator is locked out');
const inviteRow = page.getByTestId('invites').locator('tr', { hasText: invite.invite_id });
await inviteRow.getByRole('button', { name: 'Revoke this invite link' }).click();
await inviteRow.filter({ hasText: 'revoked' }).waitFor();
assert.ok((await inviteRow.textContent()).includes('2 (no limit)'), await inviteRow.textContent());
const refused = await fetch(BASE + '/api/v1/invites/check', {
  method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ invite_token: invite.invite_token }),
});
assert.equal(refused.status, 403, 'a revoked link admits nobody');
await shot('07c-admin-revoked');

// A stored risk-only prediction: the reveal says it carries no attention, with no chart and no
// question about a vehicle; the server was asked once, after the rating was stored.
await page.goto(BASE + '/rate');
const asksBefore = predictionAsks.length;
await rateByKeyboard('3');
await page.getByTestId('engine').filter({ hasText: 'prediction stored on the server' }).waitFor({ state: 'attached' });
await page.getByTestId('no-attention').waitFor();
assert.equal(await page.getByTestId('explains').count(), 0, 'no question about a highlighted vehicle');
assert.equal(await page.locator('.reveal .chart').count(), 0, 'no empty attention chart');
assert.deepEqual(predictionAsks.slice(asksBefore), [200]);
await shot('07b-risk-only-reveal');
// y answers no question here: the revealed rating is stored without an answer.
const riskOnlyClip = (await page.locator('.clip-id').textContent()).replace('Clip ', '').trim();
await page.keyboard.press('y');
await page.keyboard.press('4');
await page.keyboard.press('Enter');
await page.locator('.clip-id').filter({ hasNotText: riskOnlyClip }).waitFor();
await page.waitForFunction(() => JSON.parse(localStorage.getItem('scenerisk.queue') || '[]').length === 0, null, { timeout: 20000 });
const riskOnlyRevealed = (await api('GET', `/api/v1/campaigns/${campaign.id}/ratings`))
  .filter((r) => r.clip_id === riskOnlyClip && r.phase === 'revealed');
assert.equal(riskOnlyRevealed.length, 1, 'the revealed rating of the risk-only clip is stored');
assert.equal(riskOnlyRevealed[0].explains_risk ?? null, null, 'y recorded no answer to a question not asked');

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
// One decimal, and the change against the unedited clip in points.
assert.match(riskAfter, /^\d+\.\d % \(/);
const change = await page.getByTestId('risk-change').textContent();
const riskOf = (text) => parseFloat(text);
const points = riskOf(riskAfter) - riskOf(riskBefore);
assert.ok(change.includes(`against the unedited clip (${riskBefore})`), change);
assert.ok(Math.abs(points) < 0.05 ? change.startsWith('no change') : Math.abs(parseFloat(change) - points) <= 0.11, `${change} vs ${points}`);
results.demo_whatif = { vehicle: other.id, riskBefore, riskAfter, change };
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

// Speed what-if: the selected vehicle's speed, over its whole trajectory (still checked), to 0.
const speed = page.getByLabel('Speed of the selected vehicle (m/s)');
const riskNumber = async () => page.getByTestId('risk').getAttribute('data-risk');
const beforeSpeed = await riskNumber();
const oldSpeed = Number(await speed.inputValue());
assert.ok(oldSpeed > 1, `speed of ${other.id}: ${oldSpeed}`);
await speed.fill('0');
await speed.press('Enter');
await page.waitForFunction((before) => document.querySelector('[data-testid=risk]').dataset.risk !== before, beforeSpeed, { timeout: 5000 });
assert.equal(Number(await speed.inputValue()), 0, 'the speed field shows the edited speed');
results.demo_speed = { vehicle: other.id, from_ms: oldSpeed, risk_before: Number(beforeSpeed), risk_after: Number(await riskNumber()), change: await page.getByTestId('risk-change').textContent() };
log('speed what-if', results.demo_speed);

// Loading your own file: every rejected line listed as file:line: message, styled as an error;
// a second load of the same ids replaces them instead of listing them twice.
const sampleLines = fs.readFileSync(path.join(here, '../../public/clips/samples.jsonl'), 'utf8').trim().split('\n');
const own = JSON.parse(sampleLines[0]);
own.clip_id = 'e2e-own-clip';
const picker = page.getByLabel('Load clips from a JSON Lines file');
const optionCount = async () => page.getByLabel('Clip', { exact: true }).locator('option').count();
const listed = await optionCount();
await picker.setInputFiles({ name: 'mine.jsonl', mimeType: 'application/x-ndjson', buffer: Buffer.from(`${JSON.stringify(own)}\n${sampleLines[1].slice(0, 200)}\n`) });
const report = page.getByTestId('load-report');
await report.filter({ hasText: 'mine.jsonl: added 1 clip(s) (e2e-own-clip); 1 problem(s)' }).waitFor();
assert.match(await report.locator('.rejected li').first().textContent(), /^mine\.jsonl:2: /);
assert.equal(await report.getAttribute('role'), 'alert');
assert.equal(await report.evaluate((el) => getComputedStyle(el).color), 'rgb(164, 0, 29)', 'errors look like errors');
assert.equal(await optionCount(), listed + 1);
assert.equal(await page.getByLabel('Clip', { exact: true }).inputValue(), String(listed), 'the loaded clip is shown');
await picker.setInputFiles({ name: 'samples.jsonl', mimeType: 'application/x-ndjson', buffer: Buffer.from(sampleLines.join('\n')) });
await report.filter({ hasText: `samples.jsonl: replaced ${sampleLines.length} listed clip(s) with the same id` }).waitFor();
assert.equal(await report.locator('.rejected li').count(), 0);
assert.equal(await report.getAttribute('role'), 'status');
assert.equal(await optionCount(), listed + 1, 'no id listed twice');
await shot('10b-demo-load');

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

// A phone (390 × 844, touch): a second annotator joins and rates a clip by touch alone. No
// sideways scrolling, a nav that fits, a road view at least 150 px high, 44 px tap targets.
const phoneInvite = await api('POST', `/api/v1/campaigns/${campaign.id}/invites`, {});
// The ids of the objects of `clip`'s frame `f` within 40 m of the ego along the road, sorted.
const within40 = (clip, f) => {
  const ego = clip.frames[f].objects.find((o) => o.id === clip.ego_id);
  return clip.frames[f].objects.filter((o) => Math.abs(o.x - ego.x) <= 40).map((o) => o.id).sort();
};
const phone = await browser.newContext({ viewport: { width: 390, height: 844 }, deviceScaleFactor: 3, isMobile: true, hasTouch: true });
const mobile = await phone.newPage();
mobile.on('pageerror', (e) => errors.push(String(e)));
mobile.on('console', (m) => { if (m.type() === 'error' && m.text().startsWith('CSP violation')) errors.push(m.text()); });
await mobile.addInitScript(reportViolations);
const phoneShot = async (name) => mobile.screenshot({ path: path.join(ART, `${name}.png`), fullPage: true });
const fitsTheScreen = async (where) => {
  const wide = await mobile.evaluate(() => ({ scroll: document.documentElement.scrollWidth, inner: innerWidth }));
  assert.ok(wide.scroll <= wide.inner, `${where}: page ${wide.scroll} px wide on a ${wide.inner} px screen`);
  for (const link of await mobile.locator('header.top a').all()) {
    const b = await link.boundingBox();
    assert.ok(b.x >= 0 && b.x + b.width <= 390 && b.height >= 44, `${where}: nav link ${await link.textContent()} at ${JSON.stringify(b)}`);
  }
};
const tapTargets = async (where) => {
  const small = await mobile.evaluate(() => [...document.querySelectorAll('main button, main select, main a.button, main input:not([type=checkbox]), main label:has(input[type=checkbox]), header a')]
    .filter((el) => el.offsetParent !== null)
    .map((el) => ({ name: el.getAttribute('aria-label') || el.textContent.trim() || el.type, h: Math.round(el.getBoundingClientRect().height) }))
    .filter((t) => t.h < 44));
  assert.deepEqual(small, [], `${where}: tap targets under 44 px high`);
};
await mobile.goto(new URL(phoneInvite.url).pathname.replace(/^/, BASE));
await mobile.getByTestId('invite-valid').waitFor();
await fitsTheScreen('join');
await mobile.getByLabel('Your name').fill('phone-annotator');
await mobile.getByRole('button', { name: 'Join the campaign' }).tap();
await mobile.getByRole('heading', { name: 'How to rate' }).waitFor();
await mobile.getByRole('link', { name: 'Start rating' }).tap();
await mobile.locator('.clip-id').waitFor();
await mobile.locator('.player canvas').waitFor();
await mobile.waitForTimeout(300);
await fitsTheScreen('rate');
await tapTargets('rate');
const road = await mobile.locator('.player canvas').boundingBox();
assert.ok(road.height >= 300 && road.x >= 0 && road.x + road.width <= 390, `road view ${JSON.stringify(road)}`);
// The phone shows the desktop's ±40 m, the road up the screen: every vehicle within 40 m of the
// ego is drawn, and the rating buttons are on the same screen.
const phoneView = mobile.locator('.player canvas');
assert.equal(await phoneView.getAttribute('data-view-ahead-m'), '40.0');
assert.equal(await phoneView.getAttribute('data-view-behind-m'), '40.0');
const phoneHeld = await mobile.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.held')).clip);
await mobile.getByRole('button', { name: 'Pause (space)' }).tap();
const phoneFrame = Number((await mobile.locator('.frame-no').textContent()).split('/')[0]) - 1;
assert.deepEqual((await phoneView.getAttribute('data-drawn')).split(',').sort(), within40(phoneHeld, phoneFrame), `frame ${phoneFrame + 1}`);
const lastButton = await mobile.locator('.scale button.rate').last().boundingBox();
assert.equal(await mobile.locator('kbd.key-hint').first().isVisible(), false, 'no keyboard hints on a touch screen');
assert.equal(await phoneView.evaluate((el) => getComputedStyle(el).touchAction), 'manipulation', 'a swipe on the road scrolls the page');
results.phone = { road_view_px: [Math.round(road.width), Math.round(road.height)], view_ahead_m: 40,
  drawn: within40(phoneHeld, phoneFrame).length, rating_buttons_bottom_px: Math.round(lastButton.y + lastButton.height) };
await phoneShot('12-phone-rate');
const phoneClip = (await mobile.locator('.clip-id').textContent()).replace('Clip ', '');
await mobile.locator('button.rate[data-value="1"]').tap();
await mobile.getByRole('button', { name: 'Submit rating (Enter)' }).tap();
await mobile.getByTestId('model-risk').filter({ hasText: 'The model thinks' }).waitFor();
await mobile.getByTestId('own-rating').filter({ hasText: '+1 risky' }).waitFor();
// Every clip has a stored risk-only prediction by now: nothing to ask about a vehicle.
await mobile.getByTestId('no-attention').waitFor();
await mobile.getByRole('group', { name: 'Risk rating after seeing the model' }).locator('button.rate[data-value="2"]').tap();
await fitsTheScreen('reveal');
await tapTargets('reveal');
await phoneShot('13-phone-reveal');
await mobile.getByRole('button', { name: 'Next clip (Enter)' }).tap();
await mobile.locator('.clip-id').filter({ hasNotText: phoneClip }).waitFor();
await mobile.waitForFunction(() => JSON.parse(localStorage.getItem('scenerisk.queue') || '[]').length === 0, null, { timeout: 20000 });
const phoneMe = await mobile.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.annotator')).annotator_id);
const phoneRatings = (await api('GET', `/api/v1/campaigns/${campaign.id}/ratings`)).filter((r) => r.annotator_id === phoneMe);
assert.deepEqual(phoneRatings.map((r) => [r.clip_id, r.phase, r.value, r.explains_risk ?? null]).sort(),
  [[phoneClip, 'blind', 1, null], [phoneClip, 'revealed', 2, null]].sort(), JSON.stringify(phoneRatings));
log('phone: rated', phoneClip, 'by touch; road view', results.phone.road_view_px);

// Offline reload: the service worker serves the app shell (its own network is off too), the
// clip held before the reload comes back, a rating waits in the outbox, the model runs from the
// cache, and the outbox drains once the network is back.
await mobile.waitForFunction(() => navigator.serviceWorker.controller !== null, null, { timeout: 20000 });
const heldClip = (await mobile.locator('.clip-id').textContent()).replace('Clip ', '');
await phone.setOffline(true);
const [worker] = phone.serviceWorkers();
assert.ok(worker, 'a service worker runs');
assert.equal(await worker.evaluate(() => fetch('/').then(() => 'online', () => 'offline')), 'offline', "the worker's network is off");
await mobile.reload();
await mobile.locator('.clip-id').filter({ hasText: heldClip }).waitFor();
assert.equal(await mobile.title(), 'Rate clips · SceneRisk');
await mobile.locator('button.rate[data-value="-1"]').tap();
await mobile.getByRole('button', { name: 'Submit rating (Enter)' }).tap();
await mobile.locator('.outbox').filter({ hasText: '1 rating(s) waiting' }).waitFor();
await mobile.getByTestId('engine').filter({ hasText: 'computed in your browser by /models/default.srm?campaign=e2e' }).waitFor({ state: 'attached', timeout: 20000 });
await phoneShot('14-phone-offline');
await phone.setOffline(false);
await mobile.waitForFunction(() => JSON.parse(localStorage.getItem('scenerisk.queue') || '[]').length === 0, null, { timeout: 20000 });
const drained = (await api('GET', `/api/v1/campaigns/${campaign.id}/ratings`))
  .filter((r) => r.annotator_id === phoneMe && r.clip_id === heldClip);
assert.deepEqual(drained.map((r) => [r.phase, r.value]), [['blind', -1]], 'the offline rating arrived once');
log('phone: reloaded offline, rated', heldClip, 'and the outbox drained online');

// The same clips on the phone and on the desktop: the demo's sample clip, frame by frame, draws
// every vehicle within 40 m of the ego on both.
for (const [where, tab] of [['phone', mobile], ['desktop', page]]) {
  await tab.goto(BASE + '/demo');
  await tab.getByTestId('ms').filter({ hasText: 'ms' }).waitFor();
  for (const f of [0, 12, 24, 35]) {
    await tab.getByLabel('Frame', { exact: true }).fill(String(f));
    await tab.waitForFunction((n) => document.querySelector('.frame-no').textContent.startsWith(`${n}/`), f + 1);
    assert.deepEqual((await tab.locator('.player canvas').getAttribute('data-drawn')).split(',').sort(), within40(sample, f), `${where}, frame ${f + 1}`);
  }
}
await phoneShot('15-phone-demo');
await phone.close();

// A campaign that asks for one full play: the rating buttons unlock once the clip has played to
// its last frame, and the export keeps how long it played.
const fullPlay = await api('POST', '/api/v1/campaigns', { name: 'e2e full play', overlap: 1, gold_rate: 0, require_full_play: true });
assert.equal(fullPlay.require_full_play, true);
await api('POST', `/api/v1/campaigns/${fullPlay.id}/clips`, clips.trim().split('\n')[0] + '\n', 'application/x-ndjson');
const fullInvite = await api('POST', `/api/v1/campaigns/${fullPlay.id}/invites`, {});
const watcher = await api('POST', '/api/v1/join', { invite_token: fullInvite.invite_token, name: 'e2e-watcher' });
const watching = await (await browser.newContext({ viewport: { width: 1000, height: 1100 } })).newPage();
await watching.addInitScript((me) => localStorage.setItem('scenerisk.annotator', JSON.stringify(me)), watcher);
await watching.goto(BASE + '/rate');
await watching.getByTestId('watch-first').waitFor();
assert.equal(await watching.locator('.scale button.rate').first().isDisabled(), true, 'locked before a full play');
await watching.keyboard.press('4');
assert.equal(await watching.locator('button.rate.selected').count(), 0, 'keys are locked too');
await watching.getByTestId('watch-first').waitFor({ state: 'detached', timeout: 15000 });
await watching.keyboard.press('4');
await watching.keyboard.press('Enter');
await watching.getByTestId('model-risk').waitFor();
await watching.waitForFunction(() => JSON.parse(localStorage.getItem('scenerisk.queue') || '[]').length === 0, null, { timeout: 20000 });
const [watched] = await api('GET', `/api/v1/campaigns/${fullPlay.id}/ratings`);
assert.ok(watched.watched_ms >= 3000, `a full play of 36 frames at 10 Hz is about 3.6 s: ${watched.watched_ms} ms`);
results.full_play_watched_ms = watched.watched_ms;
log('full play: unlocked after', watched.watched_ms, 'ms of playback');

// API reads travel compressed (a clip from `next` is 29–60 KB of JSON).
const compressed = await fetch(BASE + `/api/v1/campaigns/${campaign.id}/ratings`, { headers: { Authorization: `Bearer ${ADMIN}`, 'Accept-Encoding': 'gzip' } });
assert.equal(compressed.headers.get('content-encoding'), 'gzip');

assert.deepEqual(errors.filter((e) => !e.includes('net::ERR_FAILED') && !e.includes('Failed to load resource')), [], 'no page errors');
fs.writeFileSync(path.join(ART, 'e2e-results.json'), JSON.stringify(results, null, 2));
log('results', JSON.stringify(results));
await browser.close();
log('PASS');
