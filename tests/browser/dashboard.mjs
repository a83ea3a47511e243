// Drives the dashboard in Debian's headless Chromium, on a phone-sized screen: logs in, waits
// for the live stream, reports READY (the Rust test then replays a fall), waits for the alert
// to appear, acknowledges it, and once told the replay is over (REPLAYED on stdin) opens the
// person's day, counts the timeline's bars, prints what each says (the Together lane's with its
// fill and whether it is faint) and reads the posture minutes and the minutes with someone.
// Usage: node dashboard.mjs BASE_URL USERNAME PASSWORD. Prints one line per step.
import { launch } from "./launch.mjs";
import { createInterface } from "node:readline";

// Lines from the test on standard input ("REPLAYED" once the robot's replay has ended).
const input = createInterface({ input: process.stdin });
const replayed = new Promise((resolve) => input.on("line", (l) => { if (l.trim() === "REPLAYED") resolve(); }));

const [base, username, password] = process.argv.slice(2);
const { browser, fail } = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 390, height: 844 }, isMobile: true });
  page.on("pageerror", (e) => console.log(`PAGEERROR ${e.message}`));
  await page.goto(base + "/");
  await page.fill("#username", username);
  await page.fill("#password", "wrong password");
  await page.click("#login-button");
  await page.waitForSelector("#login-error:has-text('wrong')", { timeout: 10000 });
  await page.fill("#password", password);
  await page.click("#login-button");
  await page.waitForSelector("[data-testid=live]:has-text('live')", { timeout: 10000 });
  await page.waitForSelector("[data-testid=persons] button", { timeout: 10000 });
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  if (overflow > 0) await fail(`the page is ${overflow}px wider than a phone screen`);
  console.log("READY");

  const alert = await page.waitForSelector("[data-testid=alerts] li[data-alert]", { timeout: 90000 });
  const id = await alert.getAttribute("data-alert");
  const text = await alert.innerText();
  console.log(`ALERT ${id} ${JSON.stringify(text)}`);
  await alert.$eval("button.ack", (b) => b.click());
  await page.waitForSelector(`li[data-alert="${id}"][data-state="acknowledged"]`, { timeout: 10000 });
  console.log(`ACKED ${id}`);
  // the person asked the robot for help: the row says so, live
  const answer = await page.waitForSelector(`[data-testid=alerts] li[data-alert="${id}"] .answer`, { timeout: 20000 });
  console.log(`ANSWER ${await answer.innerText()}`);

  // The day's timeline, once the whole replay is stored: standing, then lying (posture bars).
  await replayed;
  let bars = 0;
  for (let i = 0; i < 40 && bars < 2; i++) {
    await page.click("[data-testid=persons] button");
    await page.waitForTimeout(250);
    bars = await page.$$eval("[data-testid=timeline] svg rect.episode[data-lane=posture]", (r) => r.length);
  }
  console.log(`TIMELINE ${bars}`);
  // what each bar says when pointed at (its title), one line per bar
  const titles = await page.$$eval("[data-testid=timeline] svg rect.episode title", (t) => t.map((e) => e.textContent));
  for (const t of titles) console.log(`BAR ${t}`);
  // the bars drawn faint (unsure answers)
  const faint = await page.$$eval("[data-testid=timeline] svg rect.episode[fill-opacity='0.35'] title", (t) => t.map((e) => e.textContent));
  for (const t of faint) console.log(`FAINT ${t}`);
  // the Together lane (interactions with another person): one line per bar, and its faint ones
  const together = await page.$$eval("[data-testid=timeline] svg rect.episode[data-lane=together]", (r) =>
    r.map((e) => `${e.getAttribute("fill-opacity") === "0.35" ? "faint" : "solid"} ${e.getAttribute("fill")} ${e.querySelector("title").textContent}`));
  for (const t of together) console.log(`TOGETHER ${t}`);
  console.log(`WITH_SOMEONE ${await page.innerText("[data-testid=with-someone]")}`);
  // bars that may be someone else's (several people in view, nobody identified)
  const unknown = await page.$$eval("[data-testid=timeline] svg rect.episode[data-who=unknown] title", (t) => t.map((e) => e.textContent));
  for (const t of unknown) console.log(`UNIDENTIFIED ${t}`);
  console.log(`NOT_COUNTED ${await page.innerText("[data-testid=not-counted]")}`);
  // the daily summary's posture minutes (label=minutes;...)
  const minutes = await page.$$eval("#posture-minutes tr", (rows) =>
    rows.map((r) => Array.from(r.querySelectorAll("td")).map((td) => td.innerText).join("=")).join(";"));
  console.log(`POSTURE_MINUTES ${minutes}`);
  const robot = await page.getAttribute("[data-testid=robots] li[data-robot]", "data-robot");
  console.log(`ROBOT ${robot}`);
  // what the service found of the robot's camera, if it levels its frames
  const camera = await page.$$eval("[data-testid=robots] [data-testid=camera]", (c) => c.map((e) => e.textContent));
  for (const c of camera) console.log(`CAMERA ${c.trim()}`);
  await browser.close();
  process.exit(0);
} catch (e) {
  await fail(e.message.split("\n")[0]);
}
