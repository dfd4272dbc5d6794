// What the end-to-end scripts share: the server under test and the admin token (env BASE_URL,
// ADMIN_TOKEN), the screenshot dir (ARTIFACTS), an admin API call that must succeed, and the
// headless system Chromium they drive.
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import assert from 'node:assert/strict';

export const BASE = process.env.BASE_URL ?? 'http://127.0.0.1:8080';
export const ADMIN = process.env.ADMIN_TOKEN ?? 'e2e-admin-token';
export const ART = process.env.ARTIFACTS ?? 'test-artifacts';
fs.mkdirSync(ART, { recursive: true });

// `method url` with the admin token and `body` (JSON unless a string of `type`); its JSON answer,
// failing the test on any other status than 2xx.
export async function api(method, url, body, type = 'application/json') {
  const res = await fetch(BASE + url, {
    method,
    headers: { Authorization: `Bearer ${ADMIN}`, ...(body ? { 'Content-Type': type } : {}) },
    body: body === undefined ? undefined : typeof body === 'string' ? body : JSON.stringify(body),
  });
  const text = await res.text();
  assert.ok(res.ok, `${method} ${url}: ${res.status} ${text}`);
  return JSON.parse(text);
}

// Headless Chromium (CHROMIUM, else /usr/bin/chromium) without the background traffic that would
// mix into the tests' requests.
export const launch = () => chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
});
