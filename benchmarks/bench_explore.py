"""Benchmark: how fast ``kitune explore`` answers, measured in the browser.

Starts the explorer on a free local port, opens it in headless Chromium (Debian's package,
driven by Playwright) and changes k_I, θ_d and the sample time many times. For each change it
measures, inside the page, from the key press that commits the value to the redraw:

1. the linear views: the numbers at θ_d replaced and two animation frames later -- target
   200 ms (the figures' canvases may finish later: the page shows main-thread tasks of
   180-300 ms after a change, not yet attributed; this times the numbers); the page's
   first change is printed apart (it costs a one-time 0.4-0.6 s of the page's first round
   trip, 80 ms of it on the server);
2. the simulated step: its metrics line replaced -- target 1 s;

against a baseline measured in the same run: the same views computed in Python without the
page (``Explorer.margins`` and ``loop_views``, the step's ``Explorer.step``), so the ratio
says what the page and its websocket add. ``--screenshots DIR`` also saves the page.

Run: ``python benchmarks/bench_explore.py [--preset bonnaud2015-rig] [--changes 20]``.
"""

import argparse
import pathlib
import shutil
import statistics
import time

from playwright.sync_api import expect, sync_playwright

from kitune.reports.explore import Explorer, Settings, serve

#: In the page: find an element through the shadow roots, and time from the next Enter on
#: an input to the replacement of a target element (plus two animation frames).
_JS = """
([inputSel, targetSel]) => {
  const deep = (root, sel) => {
    const hit = root.querySelector(sel);
    if (hit) return hit;
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { const f = deep(el.shadowRoot, sel); if (f) return f; }
    }
    return null;
  };
  const find = (sel) => {  // "host inner": the inner element inside the host's shadow root
    const [host, inner] = sel.split(' ');
    const el = deep(document, host);
    return inner ? deep(el.shadowRoot || el, inner) : el;
  };
  const input = find(inputSel);
  const target = find(targetSel);
  return {done: new Promise((resolve) => {
    let t0 = null;
    input.addEventListener('keydown', (e) => { if (e.key === 'Enter') t0 = performance.now(); },
                           {capture: true, once: true});
    const root = target.shadowRoot || target.getRootNode();
    const obs = new MutationObserver(() => {
      if (t0 === null) return;
      obs.disconnect();
      requestAnimationFrame(() => requestAnimationFrame(() => resolve(performance.now() - t0)));
    });
    obs.observe(root, {subtree: true, childList: true, characterData: true});
  })};
}
"""


def timed_change(page, input_css, target_css, value):
    """Type ``value`` into the input and press Enter; ms until ``target_css`` is redrawn."""
    pending = page.evaluate_handle(_JS, [f"{input_css} input", target_css])
    box = page.locator(f"{input_css} input").first
    box.fill(str(value))
    box.press("Enter")
    return page.evaluate("(h) => h.done", pending)


def python_baseline(settings, changes):
    ex = Explorer(settings)
    lin, sim = [], []
    for j in range(changes):
        ex.update(k_i=settings.k_i * (1.05 + 0.01 * j) if settings.k_i else 0.1 + 0.005 * j)
        t0 = time.perf_counter()
        ex.loop_views(ex.margins())
        lin.append(1e3 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        ex.step()
        sim.append(1e3 * (time.perf_counter() - t0))
    return lin, sim


def stats(values):
    return (f"median {statistics.median(values):7.1f} ms, max {max(values):7.1f} ms "
            f"({len(values)} changes)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="bonnaud2015-rig")
    ap.add_argument("--changes", type=int, default=20)
    ap.add_argument("--screenshots", type=pathlib.Path)
    args = ap.parse_args()
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("needs Debian's chromium (apt-get install -y chromium)")
    settings = Settings(preset=args.preset)
    server = serve(settings, show=False, threaded=True)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True)
            page = browser.new_page(viewport={"width": 1500, "height": 1300})
            page.goto(server.url, wait_until="networkidle")
            expect(page.locator("td[data-key='gain_margin']")).to_be_visible(timeout=60000)
            expect(page.locator(".kitune-step")).to_contain_text("rise", timeout=60000)
            k0 = float(page.locator(".kitune-command textarea").input_value()
                       .split("--k-i ")[1].split()[0])
            linear, step, theta = [], [], []
            for j in range(args.changes):
                linear.append(timed_change(page, ".kitune-k", "td[data-key='gain_margin']",
                                           repr(k0 * (1.05 + 0.01 * j))))
                expect(page.locator(".kitune-step")).to_contain_text("rise", timeout=60000)
            for j in range(args.changes):
                step.append(timed_change(page, ".kitune-k", ".kitune-step",
                                         repr(k0 * (0.9 - 0.01 * j))))
            for j in range(args.changes):
                theta.append(timed_change(page, ".kitune-theta", "td[data-key='gain_margin']",
                                          repr(40.0 + j)))
                expect(page.locator(".kitune-step")).to_contain_text("rise", timeout=60000)
            if args.screenshots is not None:
                args.screenshots.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(args.screenshots / "explore.png"), full_page=True)
                page.locator(".kitune-ts input").fill("0.01")
                page.locator(".kitune-ts input").press("Enter")
                expect(page.locator("td[data-key='sampled.gain_margin']")).to_be_visible()
                expect(page.locator(".kitune-step")).to_contain_text("rise", timeout=60000)
                page.wait_for_timeout(500)
                page.screenshot(path=str(args.screenshots / "explore-sampled.png"),
                                full_page=True)
            browser.close()
    finally:
        server.stop()
    base_lin, base_sim = python_baseline(Settings(preset=args.preset), args.changes)
    print(f"kitune explore on {args.preset}, in headless Chromium, 2 cores")
    print("  each k_I change [ms]:", " ".join(f"{v:.0f}" for v in linear))
    print(f"  the page's first change           : {linear[0]:7.1f} ms   (target <= 200 ms)")
    print(f"  k_I typed -> linear views, later  : {stats(linear[1:])}   (target <= 200 ms)")
    print(f"  theta_d typed -> linear views     : {stats(theta)}")
    print(f"  k_I typed -> step response shown  : {stats(step)}   (target <= 1000 ms)")
    print(f"  baseline, the same views in Python: linear {stats(base_lin)}; step "
          f"{stats(base_sim)}")
    print(f"  ratio page / Python (medians)     : linear "
          f"{statistics.median(linear[1:]) / statistics.median(base_lin):.1f}x, step "
          f"{statistics.median(step) / statistics.median(base_sim):.1f}x")


if __name__ == "__main__":
    main()
