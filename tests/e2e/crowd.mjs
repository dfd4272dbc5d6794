// End-to-end test of a crowd study on a phone against a running `scenerisk serve`, in headless
// system Chromium through playwright-core: a Prolific participant arrives with
// ?PROLIFIC_PID=…&STUDY_ID=…&SESSION_ID=…, is not asked for a name, accepts the consent, rates the
// quota of clips by touch, sees the completion code, the button to the completion URL and the
// automatic redirect's countdown (and stays); then
// opens the same link again on another device and is told they have finished (the same
// annotator, resumed by id). Env: BASE_URL, ADMIN_TOKEN, ARTIFACTS (screenshot dir).
import { ADMIN, ART, BASE, api, launch } from './common.mjs';
import fs from 'node:fs';
import path from 'node:path';
import assert from 'node:assert/strict';

const here = path.dirname(new URL(import.meta.url).pathname);
const log = (...a) => console.log('[crowd]', ...a);


const QUOTA = 2;
const CODE = 'E2E-C0DE';
const COMPLETE = `https://app.prolific.com/submissions/complete?cc=${CODE}`;
const CONSENT = 'I agree to rate lane changes for this study.\nMy ratings are stored with my Prolific ID.';
const campaign = await api('POST', '/api/v1/campaigns', {
  name: 'crowd e2e', overlap: 3, gold_rate: 0, quota: QUOTA, completion_code: CODE,
  completion_url: COMPLETE, completion_redirect_seconds: 60, consent_text: CONSENT,
});
await api('POST', `/api/v1/campaigns/${campaign.id}/clips`, fs.readFileSync(path.join(here, 'clips.jsonl'), 'utf8'), 'application/x-ndjson');
const invite = await api('POST', `/api/v1/campaigns/${campaign.id}/invites`, {});
const link = `${BASE}${new URL(invite.url).pathname}?PROLIFIC_PID=5f0e2e000000000000000001&STUDY_ID=study-e2e&SESSION_ID=session-e2e`;

const browser = await launch();
const errors = [];
const phoneContext = () => browser.newContext({ viewport: { width: 390, height: 844 }, deviceScaleFactor: 3, isMobile: true, hasTouch: true });
const open = async (context) => {
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  return page;
};
const phone = await phoneContext();
const mobile = await open(phone);
const shot = async (page, name) => page.screenshot({ path: path.join(ART, `${name}.png`), fullPage: true });
const fitsTheScreen = async (page, where) => {
  const wide = await page.evaluate(() => ({ scroll: document.documentElement.scrollWidth, inner: innerWidth }));
  assert.ok(wide.scroll <= wide.inner, `${where}: page ${wide.scroll} px wide on a ${wide.inner} px screen`);
};

// The platform gave an id: no name field, one Start button.
await mobile.goto(link);
await mobile.getByTestId('invite-valid').waitFor();
assert.equal(await mobile.getByLabel('Your name').count(), 0, 'no name field when the platform gave an id');
await fitsTheScreen(mobile, 'join');
await mobile.getByTestId('start-study').tap();

// The consent comes before the instructions.
await mobile.getByTestId('consent-text').waitFor();
assert.equal(await mobile.getByTestId('consent-text').textContent(), CONSENT);
await fitsTheScreen(mobile, 'consent');
await shot(mobile, 'crowd-1-phone-consent');
await mobile.getByTestId('consent-accept').tap();
await mobile.getByRole('heading', { name: 'How to rate' }).waitFor();
await mobile.getByRole('link', { name: 'Start rating' }).tap();

// The quota of clips, by touch.
const rated = [];
for (let i = 0; i < QUOTA; i++) {
  await mobile.locator('.clip-id').filter({ hasNotText: rated.at(-1) ?? '\u0000' }).waitFor();
  const clip = (await mobile.locator('.clip-id').textContent()).replace('Clip ', '');
  await mobile.locator(`button.rate[data-value="${i % 2 ? -1 : 1}"]`).tap();
  await mobile.getByRole('button', { name: 'Submit rating (Enter)' }).tap();
  await mobile.getByTestId('model-risk').filter({ hasText: 'The model thinks' }).waitFor();
  rated.push(clip);
  await mobile.getByRole('button', { name: 'Next clip (Enter)' }).tap();
}

// Then the code and the button to the platform's completion URL.
await mobile.getByTestId('completion-code').filter({ hasText: CODE }).waitFor({ timeout: 30000 });
assert.equal(await mobile.getByTestId('completion-link').getAttribute('href'), COMPLETE);
assert.equal(new URL(mobile.url()).pathname, '/done');
// The automatic redirect counts down, and the participant may stay.
await mobile.getByTestId('redirect-countdown').filter({ hasText: 'Taking you to the platform in' }).waitFor();
await mobile.getByTestId('stay').tap();
await mobile.getByTestId('redirect-countdown').waitFor({ state: 'detached' });
await fitsTheScreen(mobile, 'done');
await shot(mobile, 'crowd-2-phone-code');
const first = await mobile.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.annotator')).annotator_id);
log('rated', rated, 'and was shown the code');

// The same link again, on another phone: resumed by id and told they have finished.
const again = await phoneContext();
const second = await open(again);
await second.goto(link);
await second.getByTestId('start-study').tap();
await second.getByTestId('done-message').filter({ hasText: 'You have finished this study' }).waitFor();
await second.getByTestId('completion-code').filter({ hasText: CODE }).waitFor();
await second.getByTestId('stay').tap();
const resumed = await second.evaluate(() => JSON.parse(localStorage.getItem('scenerisk.annotator')).annotator_id);
assert.equal(resumed, first, 'the same annotator, resumed by its Prolific id');
await shot(second, 'crowd-3-phone-again');

// The payment report has one row for the participant, with its ids, consent and code.
const report = await api('GET', `/api/v1/campaigns/${campaign.id}/participants`);
assert.equal(report.length, 1, JSON.stringify(report));
const [row] = report;
assert.deepEqual([row.external_id, row.study_id, row.session_id, row.blind_ratings],
  ['5f0e2e000000000000000001', 'study-e2e', 'session-e2e', QUOTA]);
assert.ok(row.consented_at && row.completed_at && row.code_shown_at, JSON.stringify(row));
assert.deepEqual(errors, [], 'no page errors');
fs.writeFileSync(path.join(ART, 'crowd-results.json'), JSON.stringify({ rated, report: row }, null, 2));
log('resumed on a second phone as annotator', resumed, '; payment report', row.suggestion, row.reasons);
await browser.close();
