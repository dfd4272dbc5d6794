// SceneRisk's offline app shell: keeps the page, the files it names (module script, wasm, styles),
// the model files and the clip files, so the app reloads without a network. Network first (a
// fresh copy is kept on every success), the cache when the network fails; navigations fall back
// to the cached page (the app routes in the browser). The API is never cached (ratings wait in
// the page's outbox), nor the on-demand WebGPU module.
const CACHE = 'scenerisk-shell-v1';
const ALWAYS = ['/models/default.srm', '/clips/samples.jsonl'];

/** The same-origin paths `index.html` names. */
function assetsOf(html) {
  const found = [...html.matchAll(/(?:href=|src=|module_or_path:\s*|from\s+)["'](\/[^"']+)["']/g)].map((m) => m[1]);
  return [...new Set(found)].filter((path) => !path.startsWith('/api/'));
}

/** Whether a same-origin GET of `path` belongs to the shell. */
function kept(path) {
  return path.startsWith('/models/') || path.startsWith('/clips/') || path.startsWith('/snippets/')
    || /^\/(scenerisk-app|styles)-[0-9a-f]+(_bg)?\.(js|wasm|css)$/.test(path);
}

/** Drops cached build files the current page no longer names (an older build's). */
async function prune(cache, html) {
  const named = new Set(assetsOf(html));
  for (const request of await cache.keys()) {
    const path = new URL(request.url).pathname;
    if (/^\/(scenerisk-app|styles)-/.test(path) && !named.has(path)) await cache.delete(request);
  }
}

self.addEventListener('install', (event) => {
  event.waitUntil((async () => {
    const cache = await caches.open(CACHE);
    const page = await fetch('/', { cache: 'no-cache' });
    const html = await page.clone().text();
    await cache.put('/', page);
    await cache.addAll([...assetsOf(html), ...ALWAYS]);
    await self.skipWaiting();
  })());
});

self.addEventListener('activate', (event) => {
  event.waitUntil((async () => {
    for (const key of await caches.keys()) if (key !== CACHE) await caches.delete(key);
    await self.clients.claim();
  })());
});

self.addEventListener('fetch', (event) => {
  const request = event.request;
  const url = new URL(request.url);
  const navigation = request.mode === 'navigate';
  if (request.method !== 'GET' || url.origin !== self.location.origin || !(navigation || kept(url.pathname))) return;
  const key = navigation ? '/' : request;
  event.respondWith((async () => {
    const cache = await caches.open(CACHE);
    try {
      const response = await fetch(request);
      if (response.status === 200) {
        const copy = response.clone();
        event.waitUntil((async () => {
          await cache.put(key, copy.clone());
          if (navigation) await prune(cache, await copy.text());
        })());
      }
      return response;
    } catch (offline) {
      const hit = await cache.match(key);
      if (hit) return hit;
      throw offline;
    }
  })());
});
