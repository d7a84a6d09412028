// How far the app is behind a live run: opens the live view's URL in Debian's Chromium
// (puppeteer-core) and, every `every` seconds for `end` seconds, reads the time the app's
// top bar shows; prints one line per reading: the Unix time when the page answered, and the
// app's time. A page busy with what it is sent answers late, so a reading's time is when
// the app could show it. The page may open before the server is up: the app retries.
//
//   node scripts/live_lag.js URL EVERY END
const puppeteer = require('puppeteer-core');
const [url, everys, ends] = process.argv.slice(2);
const t0 = Date.now(), every = Number(everys) * 1000, end = Number(ends) * 1000;
(async () => {
  const browser = await puppeteer.launch({
    executablePath: '/usr/bin/chromium', headless: 'new',
    args: ['--no-sandbox', '--disable-dev-shm-usage', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist', '--window-size=1600,1000'],
    defaultViewport: { width: 1600, height: 1000 }, protocolTimeout: 180000,
  });
  const page = await browser.newPage();
  await page.goto(url, { waitUntil: 'domcontentloaded', timeout: 120000 });
  while (Date.now() - t0 < end) {
    await new Promise(r => setTimeout(r, every));
    const text = await page.evaluate(() => document.body.innerText.slice(0, 400)).catch(() => '');
    const m = text.replace(/\n+/g, ' | ').match(/\| \/ \| (\d+\.\d+) \|/);
    console.log(`${(Date.now() / 1000).toFixed(3)} ${m ? m[1] : 'none'}`);
  }
  await browser.close();
})().catch(e => { console.error(e); process.exit(1); });
