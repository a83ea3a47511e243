// The headless Chromium both browser tests use: Debian's `chromium` package, driven by
// playwright-core; and `fail`, which reports a step's failure on stdout and exits non-zero.
import { chromium } from "playwright-core";
import { existsSync } from "node:fs";

export async function launch() {
  const executablePath = ["/usr/lib/chromium/chromium", "/usr/bin/chromium"].find(existsSync);
  const browser = await chromium.launch({
    executablePath,
    args: ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
      "--disable-background-networking", "--no-first-run"],
  });
  const fail = async (msg) => { console.log(`FAIL ${msg}`); await browser.close(); process.exit(1); };
  return { browser, fail };
}
