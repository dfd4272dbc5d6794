// WebGPU on the demo page, in headless system Chromium: without an adapter the page stays on CPU,
// says so and never fetches the WebGPU module; with one (SwiftShader, a software GPU, offered only
// with --enable-unsafe-webgpu) "Run on WebGPU" gives the CPU risk within 1e-3 and the CPU's node and
// frame attention, which then colour the view; a failed module
// fetch shows a message and leaves the CPU result. Env: BASE_URL, ARTIFACTS.
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';
import assert from 'node:assert/strict';

const BASE = process.env.BASE_URL ?? 'http://127.0.0.1:8080';
const ART = process.env.ARTIFACTS ?? 'test-artifacts';
const FLAGS = ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync'];
const log = (...a) => console.log('[webgpu]', ...a);
const results = {};

// Opens /demo in a fresh browser with `extra` flags; waits for the CPU result and the adapter check.
async function demo(name, extra, blockModule = false) {
  const browser = await chromium.launch({ executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium', args: [...FLAGS, ...extra] });
  const page = await browser.newPage({ viewport: { width: 1000, height: 1100 } });
  const requests = [];
  const errors = [];
  page.on('request', (r) => requests.push(r.url()));
  page.on('pageerror', (e) => errors.push(String(e)));
  if (blockModule) await page.route('**/scenerisk-webgpu*', (r) => r.abort());
  await page.goto(BASE + '/demo');
  await page.getByTestId('ms').filter({ hasText: 'ms' }).waitFor();
  const status = page.getByTestId('webgpu-status');
  await status.filter({ hasNotText: 'Checking' }).waitFor();
  const shot = () => page.screenshot({ path: path.join(ART, `webgpu-${name}.png`), fullPage: true });
  return { browser, page, requests, errors, status, shot, button: page.getByRole('button', { name: 'Run on WebGPU' }) };
}
const dataRisk = async (page, id) => Number(await page.getByTestId(id).getAttribute('data-risk'));
const idle = (page) => page.waitForFunction(() => !document.querySelector('.webgpu button')?.disabled, null, { timeout: 180000 });

// No adapter (Chromium without --enable-unsafe-webgpu): CPU only, said plainly, module never fetched.
{
  const d = await demo('no-adapter', []);
  assert.match(await d.status.textContent(), /No WebGPU adapter.*runs on CPU/);
  assert.ok(await d.button.isDisabled(), 'the WebGPU button is disabled without an adapter');
  assert.match(await d.page.getByTestId('backend').textContent(), /^CPU/);
  assert.ok(Number.isFinite(await dataRisk(d.page, 'risk')), 'the CPU risk is shown');
  assert.deepEqual(d.requests.filter((u) => u.includes('scenerisk-webgpu')), [], 'the WebGPU module is not fetched');
  assert.deepEqual(d.errors, [], 'no page errors');
  await d.shot();
  await d.browser.close();
  log('no adapter: CPU only, module not fetched');
}

// SwiftShader adapter: the WebGPU risk equals the CPU risk within 1e-3; first and second run timed.
{
  const d = await demo('swiftshader', ['--enable-unsafe-webgpu']);
  assert.match(await d.status.textContent(), /adapter found/);
  const cpu = await dataRisk(d.page, 'risk');
  results.cpu_ms = parseFloat(await d.page.getByTestId('ms').textContent());
  await d.button.click();
  await d.page.getByTestId('webgpu-ms').waitFor({ timeout: 180000 });
  await idle(d.page);
  const gpu = await dataRisk(d.page, 'webgpu-risk');
  results.webgpu_first_ms = parseFloat(await d.page.getByTestId('webgpu-ms').textContent());
  assert.ok(Math.abs(gpu - cpu) < 1e-3, `WebGPU risk ${gpu} vs CPU ${cpu}`);
  assert.match(await d.page.getByTestId('webgpu-backend').textContent(), /^WebGPU/);
  // The attention on screen is now WebGPU's; the page compares it with the CPU's for the same clip.
  const attention = d.page.getByTestId('webgpu-attention');
  assert.match(await attention.textContent(), /^from WebGPU/);
  assert.equal(await attention.getAttribute('data-same-kept'), 'true', 'pooling keeps the same nodes on WebGPU');
  assert.ok(Number(await attention.getAttribute('data-alpha-diff')) < 1e-3, 'node attention α agrees within 1e-3');
  assert.ok(Number(await attention.getAttribute('data-beta-diff')) < 1e-4, 'frame attention β agrees within 1e-4');
  assert.ok(Math.abs(await dataRisk(d.page, 'risk') - gpu) < 1e-6, 'the page now shows the WebGPU result');
  assert.match(await d.page.getByTestId('backend').textContent(), /^WebGPU/, 'the stats name the backend on screen');
  await d.button.click();
  await idle(d.page);
  results.webgpu_second_ms = parseFloat(await d.page.getByTestId('webgpu-ms').textContent());
  assert.ok(Math.abs(await dataRisk(d.page, 'webgpu-risk') - cpu) < 1e-3, 'second WebGPU run agrees too');
  Object.assign(results, { cpu_risk: cpu, webgpu_risk: gpu });
  assert.deepEqual(d.errors, [], 'no page errors');
  await d.shot();
  await d.browser.close();
  log('SwiftShader:', JSON.stringify(results));
}

// Adapter but the module fetch fails: a message, the CPU result stays, the button works again.
{
  const d = await demo('fetch-fails', ['--enable-unsafe-webgpu'], true);
  await d.button.click();
  await d.status.filter({ hasText: 'WebGPU failed, staying on CPU' }).waitFor();
  await idle(d.page);
  assert.ok(Number.isFinite(await dataRisk(d.page, 'risk')), 'the CPU risk is still shown');
  assert.equal(await d.page.getByTestId('webgpu-ms').count(), 0, 'no WebGPU result');
  await d.shot();
  await d.browser.close();
  log('module fetch blocked: message, CPU kept');
}

fs.writeFileSync(path.join(ART, 'webgpu-results.json'), JSON.stringify(results, null, 2));
log('PASS');
