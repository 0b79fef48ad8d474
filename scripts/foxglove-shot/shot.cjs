// Opens the host page (index.html) in headless Chromium, lets the app load the
// data source, closes the data-source sidebar and takes the screenshot.
//
//   node shot.cjs URL OUT.png [--wait-ms N] [--play-ms N]
//
// --play-ms: press Play, wait that long, press Pause (a recording: the log
// panel then shows every event so far; a seek shows only each topic's last).
// Prints what the page printed as errors and its panels' problems, and exits 1
// when the app shows none of the layout's panels.
const { chromium } = require("playwright-core");

(async () => {
  const [url, out] = process.argv.slice(2, 4);
  const option = (name, fallback) => {
    const i = process.argv.indexOf(name);
    return i < 0 ? fallback : Number(process.argv[i + 1]);
  };
  const waitMs = option("--wait-ms", 15000);
  const playMs = option("--play-ms", 0);
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
  });
  const page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
  page.on("pageerror", (e) => console.log(`page error: ${e.message}`));
  page.on("console", (m) => {
    if (m.type() === "error" && !m.text().includes("404")) console.log(`console error: ${m.text()}`);
  });
  await page.goto(url);
  await page.waitForTimeout(waitMs);
  for (const selector of ['button[aria-label="Dismiss"]', 'button[title="Data source"]']) {
    const button = await page.$(selector);
    if (button) await button.click();
  }
  if (playMs > 0) {
    await page.click('button[title="Play"]');
    await page.waitForTimeout(playMs);
    await page.click('button[title="Pause"]');
  }
  await page.waitForTimeout(3000);
  const titles = await page.$$eval(".mosaic-window-title, [data-testid=panel-mouseenter-container]", (els) => els.length);
  await page.screenshot({ path: out });
  await browser.close();
  console.log(`${out}: ${titles} panels`);
  process.exit(titles > 0 ? 0 : 1);
})();
