// A screenshot of a page in headless chromium (puppeteer-core), after a real
// wait for the WebGL scene: node screenshot.js CHROMIUM URL OUT.png
const puppeteer = require("puppeteer-core");
(async () => {
  const [chromium, url, out] = process.argv.slice(2);
  const browser = await puppeteer.launch({
    executablePath: chromium, headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--window-size=1000,700"],
  });
  const page = await browser.newPage();
  await page.setViewport({ width: 1000, height: 700 });
  await page.goto(url, { waitUntil: "networkidle2", timeout: 60000 });
  await new Promise((done) => setTimeout(done, 12000));
  await page.screenshot({ path: out });
  await browser.close();
})().catch((error) => { console.error(error); process.exit(1); });
