// End-to-end test of the campaign dashboard against a running `scenerisk serve`, in headless
// system Chromium through playwright-core: the new-campaign form with every setting, the import's
// all-or-nothing default and "skip bad lines", the reports reloading by themselves, and annotators
// of one name told apart by id. Env: BASE_URL, ADMIN_TOKEN, ARTIFACTS (screenshot dir).
import { ADMIN, ART, BASE, api, launch } from './common.mjs';
import fs from 'node:fs';
import path from 'node:path';
import assert from 'node:assert/strict';

const here = path.dirname(new URL(import.meta.url).pathname);
const log = (...a) => console.log('[dashboard]', ...a);


const browser = await launch();
const context = await browser.newContext({ viewport: { width: 1000, height: 1100 } });
const page = await context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(String(e)));
page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
const shot = async (name) => page.screenshot({ path: path.join(ART, `${name}.png`), fullPage: true });
// Report loads: counted as the page sends them, and how many of one campaign's are in flight at
// once, measured in the page itself (its fetch wrapped), so the check does not depend on when the
// browser reports a response finished.
let reportLoads = 0;
const isReport = (r) => /\/api\/v1\/campaigns\/\d+\/aggregates$/.test(new URL(r.url()).pathname);
page.on('request', (r) => { if (isReport(r)) reportLoads++; });
await page.addInitScript(() => {
  const plain = window.fetch.bind(window);
  const inFlight = new Map();
  window.__reportLoads = { most: 0, log: [], open: inFlight };
  window.fetch = (input, init) => {
    const url = new URL(typeof input === 'string' ? input : input.url, location.href).pathname;
    if (!/\/api\/v1\/campaigns\/\d+\/aggregates$/.test(url)) return plain(input, init);
    inFlight.set(url, (inFlight.get(url) ?? 0) + 1);
    window.__reportLoads.most = Math.max(window.__reportLoads.most, inFlight.get(url));
    window.__reportLoads.log.push(`${Math.round(performance.now())} start ${url} (${inFlight.get(url)})`);
    const settle = () => { inFlight.set(url, inFlight.get(url) - 1); window.__reportLoads.log.push(`${Math.round(performance.now())} end ${url}`); };
    return plain(input, init).then((r) => { settle(); return r; }, (e) => { settle(); throw e; });
  };
});

await page.goto(BASE + '/admin');
await page.getByLabel('Admin token', { exact: true }).fill(ADMIN);
await page.keyboard.press('Enter');
await page.getByTestId('choose-campaign').waitFor();

// The form starts from the server's defaults.
const field = (label) => page.getByLabel(label, { exact: true });
assert.equal(await field('Overlap').inputValue(), '5');
assert.equal(await field('Gold rate').inputValue(), '0.1');
assert.equal(await field('Lease seconds').inputValue(), '600');
assert.equal(await field('Label rule').inputValue(), 'gt0');
assert.equal(await field('Overlap').getAttribute('max'), '50');
assert.equal(await field('Lease seconds').getAttribute('max'), '604800');

// A setting the server refuses: its 422 message is shown beside the form and nothing is created.
const instructions = 'Watch the car behind the ego.\nRate the merge, not the weather.';
await field('New campaign name').fill('dashboard e2e');
await field('Instructions').fill(instructions);
await field('Overlap').fill('2');
await field('Gold rate').fill('0.2');
await field('Pause below gold score').fill('0.4');
await field('Label rule').selectOption('top');
await field('Top Q percent').fill('20');
await field('Lease seconds').fill('120');
await field('Model file URL').fill('ftp://example.org/model.srm');
await page.getByRole('button', { name: 'Create campaign' }).click();
await page.getByTestId('campaign-error').filter({ hasText: 'model_file: expected a URL path' }).waitFor();
const named = async (name) => (await api('GET', '/api/v1/campaigns')).filter((c) => c.name === name);
assert.equal((await named('dashboard e2e')).length, 0, 'a refused campaign is not created');
await shot('dash-01-refused');

// Created with every field set; the dashboard opens it and shows its settings.
await field('Model file URL').fill('/models/default.srm?dash=1');
await page.getByRole('button', { name: 'Create campaign' }).click();
const settings = page.getByTestId('campaign-settings');
await settings.filter({ hasText: '2 ratings per clip' }).waitFor();
const [listed] = await named('dashboard e2e');
const campaign = await api('GET', `/api/v1/campaigns/${listed.id}`);
assert.deepEqual(
  { ...campaign, require_full_play: undefined },
  { id: listed.id, name: 'dashboard e2e', instructions, overlap: 2, gold_rate: 0.2, gold_pause_below: 0.4,
    label_rule: 'top:20', lease_seconds: 120, model_file: '/models/default.srm?dash=1', require_full_play: undefined,
    // The crowd-study settings, left empty, are unset (the completion code is not listed then).
    quota: null, time_limit_minutes: null, completion_url: null, screened_out_message: null, consent_text: null,
    returned_url: null, attention_fail_limit: null, completion_redirect_seconds: null,
    dynamic_overlap: null, model_aware_order: false },
);
if ('require_full_play' in campaign) assert.equal(campaign.require_full_play, false, 'unticked: not required');
for (const text of ['120 s', 'top:20', '0.4', '/models/default.srm?dash=1', 'Rate the merge']) {
  assert.ok((await settings.textContent()).includes(text), `settings show ${text}: ${await settings.textContent()}`);
}
log('created campaign', campaign.id, JSON.stringify(campaign));

// "Require one full play": sent only when ticked; a server without the setting refuses it by name.
// (Before a campaign is left, its report load is let finish: one left while its load runs and
// opened again at once would overlap with itself, which the in-flight check below counts.)
const settled = async () => page.waitForFunction(() => [...window.__reportLoads.open.values()].every((n) => n === 0));
await settled();
await field('New campaign name').fill('dashboard e2e full play');
await field('Require one full play before rating').check();
await page.getByRole('button', { name: 'Create campaign' }).click();
const fullPlay = await Promise.race([
  page.getByTestId('campaign-error').filter({ hasText: 'require_full_play' }).waitFor().then(() => 'refused'),
  settings.filter({ hasText: 'full play before rating' }).waitFor().then(() => 'stored'),
]);
if (fullPlay === 'stored') {
  assert.equal((await named('dashboard e2e full play'))[0].require_full_play, true);
  await page.getByLabel('Campaign', { exact: true }).selectOption({ label: `#${campaign.id} dashboard e2e (overlap 2)` });
  await settings.filter({ hasText: '2 ratings per clip' }).waitFor();
} else {
  await field('Require one full play before rating').uncheck();
}
log('require_full_play:', fullPlay);

// A crowd study through the form's optional fields: each one filled in is stored and listed.
await settled();
await field('New campaign name').fill('dashboard e2e study');
await field('Quota (blind ratings per participant)').fill('3');
await field('Time limit (minutes)').fill('30');
await field('Completion code').fill('DASH-CODE');
await field('Completion URL').fill('https://app.prolific.com/submissions/complete?cc=DASH-CODE');
await field('Pause after failed attention checks').fill('2');
await field('Consent text').fill('I agree.');
await page.getByRole('button', { name: 'Create campaign' }).click();
await settings.filter({ hasText: '3 blind ratings per participant' }).waitFor();
const [study] = await named('dashboard e2e study');
assert.deepEqual([study.quota, study.time_limit_minutes, study.completion_code, study.attention_fail_limit, study.consent_text],
  [3, 30, 'DASH-CODE', 2, 'I agree.']);
for (const text of ['DASH-CODE', '30 min', 'asked before the instructions']) {
  assert.ok((await settings.textContent()).includes(text), `settings show ${text}: ${await settings.textContent()}`);
}
assert.equal(await field('Quota (blind ratings per participant)').inputValue(), '', 'the form is cleared');
await page.getByLabel('Campaign', { exact: true }).selectOption({ label: `#${campaign.id} dashboard e2e (overlap 2)` });
await settings.filter({ hasText: '2 ratings per clip' }).waitFor();
log('crowd study campaign', study.id, 'created through the form');

// Dynamic overlap through the form: stored with the server's confidence, and the progress line
// counts settled and open clips and the ratings still expected.
await settled();
await field('New campaign name').fill('dashboard e2e dynamic');
await field('Dynamic overlap: least ratings').fill('3');
await field('Label rule').selectOption('gt0-debiased');
await page.getByRole('button', { name: 'Create campaign' }).click();
await settings.filter({ hasText: '3 to 9 ratings per clip, settled at 80 % confidence' }).waitFor();
const [dynamicCampaign] = await named('dashboard e2e dynamic');
assert.deepEqual([dynamicCampaign.overlap, dynamicCampaign.dynamic_overlap, dynamicCampaign.label_rule],
  [9, { min: 3, max: 9, confidence: 0.8 }, 'gt0-debiased']);
const sample = fs.readFileSync(path.join(here, '../../core/samples/lane-change.jsonl'), 'utf8').trim();
await api('POST', `/api/v1/campaigns/${dynamicCampaign.id}/clips`,
  ['dyn-a', 'dyn-b'].map((id) => sample.replace('"sample-0001"', JSON.stringify(id))).join('\n') + '\n', 'application/x-ndjson');
await page.getByRole('button', { name: 'Refresh the reports' }).click();
await page.getByTestId('settling').filter({ hasText: /^Dynamic overlap: 0 clips settled · 2 open · about \d+ more ratings expected$/ }).waitFor();
await shot('dash-03b-dynamic');
await settled();
await page.getByLabel('Campaign', { exact: true }).selectOption({ label: `#${campaign.id} dashboard e2e (overlap 2)` });
await settings.filter({ hasText: '2 ratings per clip' }).waitFor();
log('dynamic campaign', dynamicCampaign.id, 'created through the form');

// An import with three bad lines: all or nothing by default, every bad line listed in the file.
const good = fs.readFileSync(path.join(here, 'clips.jsonl'), 'utf8').trim().split('\n').slice(0, 4);
const broken = (line, id, change) => { const c = JSON.parse(line); c.clip_id = id; change(c); return JSON.stringify(c); };
const bad = [
  broken(good[0], 'bad-time', (c) => { c.frames[0].t = 'soon'; }),
  broken(good[0], 'bad-fps', (c) => { c.fps = -5; }),
  broken(good[0], 'bad-width', (c) => { c.lane_width_m = 0; }),
];
const lines = [good[0], bad[0], good[1], bad[1], good[2], bad[2], good[3]];
const file = { name: 'three-bad.jsonl', mimeType: 'application/x-ndjson', buffer: Buffer.from(lines.join('\n') + '\n') };
const picker = page.getByLabel('Import clips (JSON Lines)');
await picker.setInputFiles(file);
const report = page.getByTestId('imported');
await report.filter({ hasText: 'nothing was imported because 3 line(s) are bad' }).waitFor();
const listedErrors = await page.getByTestId('import-errors').locator('li').allTextContents();
log('atomic import refused:', JSON.stringify(listedErrors));
assert.equal(listedErrors.length, 3, 'one entry per bad line');
assert.match(listedErrors[0], /^three-bad\.jsonl:2: frames\[0\]\.t: \S.*\(clip bad-time\)$/);
assert.match(listedErrors[1], /^three-bad\.jsonl:4: fps: must be > 0, got -5 \(clip bad-fps\)$/);
assert.match(listedErrors[2], /^three-bad\.jsonl:6: lane_width_m: must be > 0, got 0 \(clip bad-width\)$/);
assert.equal((await api('GET', `/api/v1/campaigns/${campaign.id}/aggregates`)).length, 0, 'nothing was imported');
await shot('dash-02-atomic-refused');

// "Skip bad lines": the good clips arrive and the progress table shows them without Refresh.
await page.getByLabel('Skip bad lines').check();
await picker.setInputFiles(file);
await report.filter({ hasText: 'imported 4 clip(s); skipped 3 bad line(s)' }).waitFor();
assert.equal(await page.getByTestId('import-errors').locator('li').count(), 3);
const ids = good.map((l) => JSON.parse(l).clip_id);
const rows = page.getByTestId('progress').locator('tbody tr');
await page.waitForFunction((n) => document.querySelectorAll('[data-testid=progress] tbody tr').length === n, ids.length, { timeout: 5000 });
assert.deepEqual((await rows.allTextContents()).map((t) => t.split(/\s/)[0]).sort(), [...ids].sort());
assert.deepEqual((await api('GET', `/api/v1/campaigns/${campaign.id}/aggregates`)).map((a) => a.clip_id).sort(), [...ids].sort());
await shot('dash-03-skipped');

// Two annotators of one name: the table (reloading by itself) tells them apart by id.
const invite = await api('POST', `/api/v1/campaigns/${campaign.id}/invites`, {});
const a = await api('POST', '/api/v1/join', { invite_token: invite.invite_token, name: 'Sam' });
const b = await api('POST', '/api/v1/join', { invite_token: invite.invite_token, name: 'Sam' });
assert.notEqual(a.annotator_id, b.annotator_id);
const people = page.getByTestId('annotators');
for (const who of [a, b]) {
  const row = people.locator('tr', { hasText: `Sam (#${who.annotator_id})` });
  await row.waitFor({ timeout: 20000 });
  await row.getByRole('button', { name: `Revoke annotator ${who.annotator_id} (Sam (#${who.annotator_id}))` }).waitFor();
}
log('annotators', a.annotator_id, b.annotator_id, 'listed apart');

// The payment report lists them too, each with why it needs a review.
const payments = page.getByTestId('payments');
for (const who of [a, b]) {
  await payments.locator('tr', { hasText: `Sam (#${who.annotator_id})` }).filter({ hasText: 'review: did not finish' }).waitFor({ timeout: 20000 });
}

// Every export says what it holds and leaves out.
const exports = page.getByTestId('exports');
assert.ok((await exports.locator('li', { hasText: 'clips.jsonl' }).textContent()).includes('leaves out gold clips'));
assert.ok((await exports.locator('li', { hasText: 'labels.txt' }).textContent()).includes('gold clips included'));
assert.ok((await exports.locator('li', { hasText: 'participants.csv' }).first().textContent()).includes('approve/review'));
await exports.scrollIntoViewIfNeeded();
await shot('dash-04-annotators-exports');

// The periodic reload pauses while the tab is hidden and resumes when it is shown again.
await page.evaluate(() => Object.defineProperty(document, 'visibilityState', { configurable: true, get: () => 'hidden' }));
await page.waitForFunction(() => true);
const before = reportLoads;
await page.waitForTimeout(16000);
assert.equal(reportLoads, before, 'no reloads while hidden');
await page.evaluate(() => {
  Object.defineProperty(document, 'visibilityState', { configurable: true, get: () => 'visible' });
  document.dispatchEvent(new Event('visibilitychange', { bubbles: true }));
});
await page.waitForFunction(() => true);
await page.waitForTimeout(1000);
assert.ok(reportLoads > before, 'reloads when shown again');
const measured = await page.evaluate(() => window.__reportLoads);
assert.equal(measured.most, 1, `never two report loads of one campaign in flight at once: ${measured.log.join('; ')}`);
log('report loads', reportLoads, 'at most', measured.most, 'in flight');

assert.deepEqual(errors.filter((e) => !e.includes('net::ERR_FAILED') && !e.includes('Failed to load resource')), [], 'no page errors');
await browser.close();
log('PASS');
