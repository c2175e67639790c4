"""Benchmark: how fast ``kitune explore`` answers, measured in the browser.

Starts the explorer on a free local port, opens it in headless Chromium (Debian's package,
driven by Playwright) and changes k_I and θ_d many times. For each change it measures, inside
the page, from the key press that commits the value:

1. the linear views: until every figure but the step's has repainted with the new data (each
   Bokeh plot's ``paint`` is wrapped to log its end) and the numbers at θ_d are replaced, then
   two animation frames, so the frame that shows them is on screen -- target 200 ms; the
   page's first change is printed apart;
2. the simulated step: until its metrics line is replaced and its figure repainted, plus two
   frames -- target 1 s;

against a baseline measured in the same run: the same views computed in Python without the
page (``Explorer.margins`` and ``loop_views``, the step's ``Explorer.step``), so the ratio
says what the page, Bokeh and the websocket add. ``--screenshots DIR`` also saves the page.

Run: ``python benchmarks/bench_explore.py [--preset bonnaud2015-rig] [--changes 20]
[--sample-time 0.01 --delay 0.01 --valve-tau 0.02]``.
"""

import argparse
import pathlib
import shutil
import statistics
import time

from playwright.sync_api import expect, sync_playwright

from kitune.reports.explore import Explorer, Settings, serve

#: In the page, once: log the end of every Bokeh plot's paint, with the plot's title.
_HOOK = """
() => {
  window.__paints = [];
  for (const v of Bokeh.index.all_views()) {
    const name = v.model.constructor.__name__;
    if (typeof v.paint !== 'function' || !(name === 'Figure' || name === 'Plot')) continue;
    const title = (v.model.title && v.model.title.text) || '';
    const paint = v.paint.bind(v);
    v.paint = (...args) => {
      const out = paint(...args);
      window.__paints.push({t: performance.now(), title});
      return out;
    };
  }
}
"""

#: In the page, per change: from the next key press (Enter, or an arrow on a slider) on the
#: input to (a) the numbers at θ_d
#: replaced and the last repaint of a linear figure before the step's result arrives, and
#: (b) the step's metrics replaced and its figure repainted; each plus two animation frames.
_JS = """
([inputSel, tableSel, stepSel, key]) => {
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
  const frames = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(
    () => r(performance.now()))));
  const input = find(inputSel);
  const table = find(tableSel);
  const step = find(stepSel);
  window.__paints = [];
  return {done: new Promise((resolve) => {
    let t0 = null, tTable = null;
    input.addEventListener('keydown', (e) => { if (e.key === key) t0 = performance.now(); },
                           {capture: true, once: true});
    const tableObs = new MutationObserver(() => {
      if (t0 !== null && tTable === null) { tTable = performance.now(); tableObs.disconnect(); }
    });
    tableObs.observe(table.shadowRoot || table.getRootNode(),
                     {subtree: true, childList: true, characterData: true});
    const stepObs = new MutationObserver(async () => {
      if (t0 === null || (step.shadowRoot || step).textContent.includes('simulating')) {
        return;
      }
      const tStep = performance.now();
      stepObs.disconnect();
      await new Promise((r) => setTimeout(r, 300));  // the step figure's repaint
      const before = window.__paints.filter((p) => p.t < tStep && !p.title.includes('step'));
      const stepPaints = window.__paints.filter((p) => p.title.includes('step'));
      const linearEnd = Math.max(tTable ?? Infinity, ...before.map((p) => p.t));
      const stepEnd = Math.max(tStep, ...stepPaints.map((p) => p.t));
      // the frames after each end, measured from the end (the page is idle again by now)
      const f0 = performance.now(); const f1 = await frames(); const frame = f1 - f0;
      resolve({linear: linearEnd - t0 + frame, step: stepEnd - t0 + frame,
               figures: new Set(before.map((p) => p.title)).size});
    });
    stepObs.observe(step.shadowRoot || step.getRootNode(),
                    {subtree: true, childList: true, characterData: true});
  })};
}
"""


def timed_change(page, input_css, value):
    """Type ``value`` into the input and press Enter; ms until the linear views and the step
    are redrawn, and how many figures repainted before the step came."""
    pending = page.evaluate_handle(_JS, [f"{input_css} input", "td[data-key='gain_margin']",
                                         ".kitune-step", "Enter"])
    box = page.locator(f"{input_css} input").first
    box.fill(str(value))
    box.press("Enter")
    return page.evaluate("(h) => h.done", pending)


def timed_slider_step(page, slider_css, key):
    """One keyboard step of the slider's handle (``key`` an arrow); as ``timed_change``."""
    handle = f"{slider_css} .noUi-handle"
    pending = page.evaluate_handle(_JS, [handle, "td[data-key='gain_margin']",
                                         ".kitune-step", key])
    page.locator(handle).first.press(key)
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
    ap.add_argument("--sample-time", type=float, help="start with this digital controller [s]")
    ap.add_argument("--delay", type=float, help="its delay [s]")
    ap.add_argument("--valve-tau", type=float, help="its valve lag [s]")
    ap.add_argument("--screenshots", type=pathlib.Path)
    args = ap.parse_args()
    loop = {"sample_time": args.sample_time, "delay": args.delay, "valve_tau": args.valve_tau}
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("needs Debian's chromium (apt-get install -y chromium)")
    settings = Settings(preset=args.preset, **loop)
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
            page.wait_for_timeout(1000)
            page.evaluate(_HOOK.strip())
            k_changes = [timed_change(page, ".kitune-k", repr(k0 * (1.05 + 0.01 * j)))
                         for j in range(args.changes)]
            theta = [timed_change(page, ".kitune-theta", repr(40.0 + j))
                     for j in range(args.changes)]
            slider = [timed_slider_step(page, ".kitune-k-slider", "ArrowRight")
                      for _ in range(args.changes)]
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
    base_lin, base_sim = python_baseline(Settings(preset=args.preset, **loop), args.changes)
    linear = [c["linear"] for c in k_changes]
    step = [c["step"] for c in k_changes + theta + slider]
    sampled = (f", Ts {args.sample_time} s, delay {args.delay} s, valve lag {args.valve_tau} s"
               if args.sample_time else ", continuous controller")
    print(f"kitune explore on {args.preset}{sampled}, in headless Chromium, 2 cores")
    print("  figures repainted per change      :",
          sorted({c["figures"] for c in k_changes + theta + slider}))
    print("  each k_I change [ms]:", " ".join(f"{v:.0f}" for v in linear))
    print(f"  the page's first change           : {linear[0]:7.1f} ms   (target <= 200 ms)")
    print(f"  k_I typed -> linear views, later  : {stats(linear[1:])}   (target <= 200 ms)")
    print(f"  theta_d typed -> linear views     : {stats([c['linear'] for c in theta])}"
          "   (target <= 200 ms)")
    print(f"  k_I slider step -> linear views   : {stats([c['linear'] for c in slider])}"
          "   (target <= 200 ms)")
    print(f"  change -> step response shown     : {stats(step)}   (target <= 1000 ms)")
    print(f"  baseline, the same views in Python: linear {stats(base_lin)}; step "
          f"{stats(base_sim)}")
    print(f"  ratio page / Python (medians)     : linear "
          f"{statistics.median(linear[1:]) / statistics.median(base_lin):.1f}x, step "
          f"{statistics.median(step) / statistics.median(base_sim):.1f}x")


if __name__ == "__main__":
    main()
