// Drives the teleoperation page in Debian's headless Chromium: logs in on the dashboard,
// follows the robot's "Drive" link, waits for the robot online and its video, takes the lease,
// drives forward with the page's button, then holds the up-arrow key and closes the page while
// the robot is still moving (the Rust test checks the robot stops).
// Usage: node teleop.mjs BASE_URL USERNAME PASSWORD [SCREENSHOT.png]. Prints one line per step;
// waits for "CLOSE" on stdin before closing the page.
import { launch } from "./launch.mjs";
import { createInterface } from "node:readline";

const input = createInterface({ input: process.stdin });
const closeNow = new Promise((resolve) => input.on("line", (l) => { if (l.trim() === "CLOSE") resolve(); }));

const [base, username, password, screenshot] = process.argv.slice(2);
const { browser, fail } = await launch();
try {
  const context = await browser.newContext({ viewport: { width: 1100, height: 800 } });
  const page = await context.newPage();
  page.on("pageerror", (e) => console.log(`PAGEERROR ${e.message}`));
  // Console errors on the drive page (the dashboard's 401 before login is expected; browsers
  // ask for a favicon we do not have).
  let onTeleop = false;
  page.on("console", (m) => {
    const url = m.location().url || "";
    if (onTeleop && m.type() === "error" && !url.endsWith("/favicon.ico")) console.log(`CONSOLE ${m.text()} ${url}`);
  });
  await page.goto(base + "/");
  await page.fill("#username", username);
  await page.fill("#password", password);
  await page.click("#login-button");
  await page.waitForSelector("[data-testid=robots] a[data-testid=drive]", { timeout: 15000 });
  await page.click("[data-testid=robots] a[data-testid=drive]");
  await page.waitForURL(/teleop\.html\?robot=/);
  onTeleop = true;
  await page.waitForSelector("[data-testid=online][data-online=true]", { timeout: 15000 });
  console.log("ONLINE");
  await page.waitForFunction(() => {
    const img = document.querySelector("[data-testid=video]");
    return img && img.complete && img.naturalWidth > 0 && Number(img.dataset.seq) > 1;
  }, null, { timeout: 15000 });
  const size = await page.$eval("[data-testid=video]", (i) => `${i.naturalWidth}x${i.naturalHeight}`);
  console.log(`VIDEO ${size}`);

  await page.click("[data-testid=lease-button]");
  await page.waitForSelector("[data-testid=lease][data-you=true]", { timeout: 10000 });
  console.log("LEASE");
  await page.waitForSelector("[data-testid=rtt][data-ms]", { timeout: 10000 });
  console.log(`RTT ${await page.getAttribute("[data-testid=rtt]", "data-ms")}`);

  // Hold the forward button for 1.5 s.
  const fwd = await page.$("[data-testid=fwd]");
  const box = await fwd.boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await page.waitForTimeout(1500);
  await page.mouse.up();
  await page.waitForFunction(() => Number(document.querySelector("[data-testid=odom]").dataset.x) > 0.05,
    null, { timeout: 10000 });
  console.log(`MOVED ${await page.getAttribute("[data-testid=odom]", "data-x")}`);
  if (screenshot) await page.screenshot({ path: screenshot });

  // Hold the up arrow: the robot moves until the page goes away.
  await page.focus("body");
  await page.keyboard.down("ArrowUp");
  await page.waitForTimeout(300);
  console.log("DRIVING");
  await closeNow;
  await page.close();
  console.log("CLOSED");
  await browser.close();
  process.exit(0);
} catch (e) {
  await fail(e.message.split("\n")[0]);
}
