"""``kitune explore``: the state against the commands it stands for, and the page in a real
headless Chromium (Debian's package, driven by Playwright): it loads without console errors,
the gain and the map change the margins to those ``kitune margins`` prints, "tune" moves the
gain to ``kitune tune``'s, "save config" writes a file ``kitune show`` reads back, and a bad
value shows the command line's message beside its control."""

import json
import math
import re
import shlex
import shutil

import numpy as np
import pytest

from kitune.reports.cli import main

pn = pytest.importorskip("panel", reason="kitune[explore] (Panel) is not installed")

from kitune.reports.explore import Explorer, Settings  # noqa: E402

PRESET = "bonnaud2015-rig"
HEADLINE = ("gain_margin", "phase_margin_deg", "delay_margin_s", "crossover_rad_s",
            "damping_min", "decay_rate")
CHROMIUM = shutil.which("chromium")


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _margins_point(capsys, k_i, theta_deg, *extra):
    code, out, _ = _cli(capsys, "margins", "--preset", PRESET, "--k-i", repr(k_i),
                        "--theta-deg", repr(theta_deg), "--method", "closed-form", "--json",
                        *extra)
    assert code == 0
    return json.loads(out)["points"][0]


@pytest.fixture(scope="module")
def explorer():
    return Explorer(Settings(preset=PRESET))


def test_the_state_is_the_command_line(explorer, capsys):
    """The views' numbers at θ_d are kitune margins' for the same command line (1e-9), the
    start is kitune tune's gain, and the commands it offers run and print those numbers."""
    code, out, _ = _cli(capsys, "tune", "--preset", PRESET, "--json")
    assert explorer.settings.k_i == json.loads(out)["k_i"]
    explorer.update(k_i=0.3, theta_d_deg=45.0)
    at = explorer.margins()["at"]
    ref = _margins_point(capsys, 0.3, 45.0)
    for key in HEADLINE:
        assert at[key] == pytest.approx(ref[key], rel=1e-9)
    margins, simulate = explorer.command_lines()
    argv = shlex.split(margins)[1:] + ["--method", "closed-form", "--json"]
    code, out, _ = _cli(capsys, *argv)
    assert code == 0 and json.loads(out)["points"][0]["gain_margin"] == pytest.approx(
        at["gain_margin"], rel=1e-12)
    code, out, _ = _cli(capsys, *shlex.split(simulate)[1:], "--json")
    run = json.loads(out)["runs"][0]
    step = explorer.step().runs[0].metrics
    assert run["metrics"]["rise_time_s"] == pytest.approx(step.rise_time_s, rel=1e-9)


@pytest.mark.parametrize("change, argv", [
    ({"k_i": -1.0}, ["--k-i", "-1"]),
    ({"theta_d_deg": 170.0}, ["--k-i", "0.1", "--theta-deg", "170"]),
    ({"set": ("dynamics.inertia", "-1")}, ["--k-i", "0.1", "--set", "dynamics.inertia=-1"]),
    ({"sample_time": -0.01}, ["--k-i", "0.1", "--sample-time", "-0.01"]),
    ({"delay": 0.01}, ["--k-i", "0.1", "--delay", "0.01"]),
    ({"payload": -1.0}, ["--k-i", "0.1", "--theta-deg", "50", "--payload", "-1"]),
    ({"payload": 2000.0}, ["--k-i", "0.1", "--theta-deg", "50", "--payload", "2000"]),
])
def test_bad_values_get_the_command_line_message(explorer, capsys, change, argv):
    """A bad change returns kitune margins' own message for it and keeps the last good state."""
    before = (explorer.settings, explorer.margins()["at"]["gain_margin"])
    message = explorer.update(**change)
    code, _, err = _cli(capsys, "margins", "--preset", PRESET, *argv)
    assert code == 2 and message is not None
    assert err.strip() == f"kitune margins: error: {message}"
    assert (explorer.settings, explorer.margins()["at"]["gain_margin"]) == before


def test_the_sampled_loop_and_the_loop_views(explorer, capsys):
    """With Ts = 10 ms: the sampled margins are kitune margins --sample-time's; the root
    locus is in the z-plane through the sampled closed loop's poles; the Bode view's sampled
    curve stops at the Nyquist frequency."""
    assert explorer.update(k_i=0.2, theta_d_deg=60.0, sample_time=0.01) is None
    m = explorer.margins()
    ref = _margins_point(capsys, 0.2, 60.0, "--sample-time", "0.01")
    for key in ("gain_margin", "phase_margin_deg", "delay_margin_s"):
        assert m["at"]["sampled"][key] == pytest.approx(ref["sampled"][key], rel=1e-9)
    v = explorer.loop_views(m)
    assert v["plane"] == "z" and v["sampled_L"][0].max() < math.pi / 0.01
    # the continuous loop's L(jω) is k b0 / (s (s² + a2 s + a1)): python-control's
    import control
    w = v["omega"][::50]
    op = m["loop"]
    assert np.allclose(v["L"][::50], control.evalfr(op.loop, 1j * w), rtol=1e-12)
    explorer.update(sample_time=None)


def test_save_config_reads_back_and_never_overwrites(explorer, tmp_path, capsys):
    explorer.update(set=("dynamics.viscous", "0.9"), sample_time=0.02)
    path = tmp_path / "joint.toml"
    explorer.save_config(str(path))
    code, out, _ = _cli(capsys, "show", "--config", str(path), "--json")
    shown = json.loads(out)
    assert code == 0 and shown["dynamics"]["viscous"] == 0.9
    assert shown["controller"]["sample_time"] == 0.02
    before = path.read_text()
    from kitune.symbolic import OptionError
    with pytest.raises(OptionError, match="save config"):
        explorer.save_config(str(path))
    assert path.read_text() == before
    explorer.update(sample_time=None)


def test_export_report_refuses_what_kitune_report_refuses(explorer, tmp_path, capsys):
    """"export report" runs kitune report as a command of its own: a file it refuses gives
    its message, and nothing is written (the browser test below writes a report)."""
    from kitune.symbolic import ActuatorError
    bad = tmp_path / "report.txt"
    code, _, err = _cli(capsys, "report", "--preset", PRESET, "--output", str(bad))
    assert code == 2
    with pytest.raises(ActuatorError) as got:
        explorer.export_report(str(bad))
    assert f"kitune report: error: {got.value}" == err.strip()
    assert list(tmp_path.iterdir()) == []


def test_the_notebook_layout():
    """kitune.explore(params) returns the Panel layout, its numbers those of the state."""
    import kitune
    layout = kitune.explore(kitune.preset(PRESET), k_i=0.2, theta_d_deg=50.0)
    assert isinstance(layout, pn.layout.Row)
    html = "".join(str(p.object) for p in layout.select(pn.pane.HTML))
    ex = Explorer(Settings(preset=PRESET, k_i=0.2, theta_d_deg=50.0))
    assert repr(float(ex.margins()["at"]["gain_margin"])) in html
    assert "rise" in html  # the step ran (at once, outside a server)


def test_the_map_bitmap_is_the_stability_map(capsys):
    """The map is one bitmap: pixel (i, j) sits at the grid's j-th angle and i-th gain (the
    gains log-spaced, on a log axis), and its colour says what kitune margins says there:
    meets GM and PM of kitune show's [tuning], stable below them, or unstable."""
    import kitune
    from kitune.reports.explore._app import _COLORS
    layout = kitune.explore(kitune.preset(PRESET), k_i=0.2, theta_d_deg=50.0)
    fig = next(p.object for p in layout.select(pn.pane.Bokeh)
               if p.object.title.text.startswith("stability"))
    (src,) = [r.data_source for r in fig.renderers if "image" in r.data_source.data]
    img = np.asarray(src.data["image"][0])
    n_k, n_th = img.shape
    x, y, dw, dh = (float(src.data[c][0]) for c in ("x", "y", "dw", "dh"))
    theta = x + (np.arange(n_th) + 0.5) * dw / n_th
    lk = np.log10(y) + (np.arange(n_k) + 0.5) * (np.log10(y + dh) - np.log10(y)) / n_k
    assert n_th > 50 and n_k > 50
    assert np.allclose(np.diff(theta), theta[1] - theta[0], rtol=1e-9)
    code, out, _ = _cli(capsys, "show", "--preset", PRESET, "--json")
    req = json.loads(out)["tuning"]
    rgba = {w: np.frombuffer(bytes(int(c[i:i + 2], 16) for i in (1, 3, 5)) + b"\xff",
                             dtype=np.uint32)[0] for w, c in _COLORS.items()}
    cells = []
    for w in _COLORS:  # of each colour: its first, middle and last pixel in raster order
        at = np.flatnonzero(img.ravel() == rgba[w])
        assert at.size, f"no {w} cell"
        cells += [(w, *divmod(int(at[q]), n_th)) for q in (0, at.size // 2, -1)]
    for what, i, j in cells:
        p = _margins_point(capsys, float(10 ** lk[i]), float(theta[j]))
        expected = ("unstable" if not p["stable"] else "meets" if (
            p["gain_margin"] >= req["gain_margin"]
            and p["phase_margin_deg"] >= req["phase_margin_deg"]) else "stable")
        assert what == expected, (i, j)


# -- the page in a browser -------------------------------------------------------------

@pytest.fixture(scope="module")
def server():
    from kitune.reports.explore import serve
    srv = serve(Settings(preset=PRESET), show=False, threaded=True)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    sync = pytest.importorskip("playwright.sync_api")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def context(browser):
    """One browser context for the module's pages: its HTTP cache keeps Bokeh's and Panel's
    scripts after the first page (each test still opens a page, and a session, of its own)."""
    ctx = browser.new_context(viewport={"width": 1500, "height": 1300},
                              permissions=["clipboard-read", "clipboard-write"])
    yield ctx
    ctx.close()


def _open(server, context):
    """A new page (a session of its own), its console errors collected, once its table shows."""
    from playwright.sync_api import expect
    page = context.new_page()
    page.problems = []
    page.on("console", lambda m: m.type == "error" and page.problems.append(m.text))
    page.on("pageerror", lambda e: page.problems.append(str(e)))
    page.goto(server.url, wait_until="networkidle")
    expect(cell(page, "gain_margin")).to_be_visible(timeout=30000)
    return page


def _close(page, folder):
    page.screenshot(path=str(folder / "explore.png"), full_page=True)
    page.close()


@pytest.fixture
def page(server, context, tmp_path):
    page = _open(server, context)
    yield page
    _close(page, tmp_path)


@pytest.fixture(scope="module")
def plain_page(server, context, tmp_path_factory):
    """One page for the tests that change only k_I and θ_d (the loop as the preset has it):
    each page is a session the server builds and the browser lays out, 5-9 s here. The first
    of them checks the page as it loads; each of them holds in any order."""
    page = _open(server, context)
    yield page
    _close(page, tmp_path_factory.mktemp("explore"))


@pytest.fixture(scope="module")
def joint_page(server, context, tmp_path_factory):
    """One page for the tests that set parameters of the joint from the searchable list; each
    compares with the commands for the page's own command line, so they hold in any order."""
    page = _open(server, context)
    yield page
    _close(page, tmp_path_factory.mktemp("explore"))


def cell(page, key):
    return page.locator(f"td[data-key='{key}']")


def numbers(page, prefix=""):
    return {k: float(cell(page, prefix + k).get_attribute("title"))
            for k in HEADLINE[:3]}


def margins_line(page):
    """The page's first command line, ``kitune margins ...``, split into its words."""
    return shlex.split(page.locator(".kitune-command textarea").input_value().splitlines()[0])


def page_options(page):
    """The options of the page's command line that describe the joint and its loop (its
    margins line without the command, k_I, θ_d and the payload)."""
    argv = margins_line(page)
    return argv[2:argv.index("--k-i")]


def command_gain(page):
    """The page's k_I and θ_d at full precision, from its command line."""
    argv = margins_line(page)
    return float(argv[argv.index("--k-i") + 1]), float(argv[argv.index("--theta-deg") + 1])


def type_into(page, css, value):
    box = page.locator(f"{css} input").first
    box.fill(str(value))
    box.press("Enter")


def settled(page, capsys, *extra):
    """Wait until the numbers on the page are kitune margins' for the page's own command line
    (1e-9; the table and the command box are redrawn by separate messages); (k_I, θ_d)."""
    refs = {}
    for _ in range(100):
        k, theta = command_gain(page)
        if (k, theta) not in refs:
            refs[k, theta] = _margins_point(capsys, k, theta, *extra)
        ref, shown = refs[k, theta], numbers(page)
        if all(shown[key] == pytest.approx(ref[key], rel=1e-9) for key in shown):
            return k, theta
        page.wait_for_timeout(150)
    raise AssertionError(f"the page shows {shown}, kitune margins {ref} at k_I {k}, "
                         f"theta_d {theta}")


def choose_parameter(page, key):
    """Pick a parameter from the searchable list: type it, take the completion, and wait until
    the page has set the value box and slider for it (the slider's label names it)."""
    from playwright.sync_api import expect
    search = page.locator(".kitune-key input")
    search.fill("")  # what an earlier test on this page searched
    search.click()
    search.press_sequentially(key, delay=20)
    expect(page.locator(".kitune-key .bk-menu")).to_contain_text(key)
    search.press("Enter")
    expect(page.get_by_text(re.compile(re.escape(key) + r" \["))).to_be_visible(timeout=15000)
    expect(page.locator(".kitune-key-value input")).to_be_enabled(timeout=15000)


def wait_changed(page, key, old):
    from playwright.sync_api import expect
    expect(cell(page, key)).not_to_have_attribute("title", old, timeout=15000)


def test_the_page_loads_and_the_gain_sets_the_margins_of_kitune_margins(plain_page, capsys):
    """The page loads without console errors and shows the step's metrics; then typing k_I,
    and moving the slider one notch (a step of 0.01 in log10 k_I, snapped to the slider's
    grid): each time the numbers shown at θ_d are those kitune margins prints for the page's
    own command line (1e-9)."""
    from playwright.sync_api import expect
    page = plain_page
    expect(page.locator(".kitune-step")).to_contain_text("rise", timeout=30000)
    assert page.problems == []
    typed = 0.3 if command_gain(page)[0] != 0.3 else 0.25  # a change, in any order of tests
    old = cell(page, "gain_margin").get_attribute("title")
    type_into(page, ".kitune-k", typed)
    wait_changed(page, "gain_margin", old)
    k, theta = settled(page, capsys)
    assert k == typed
    old = cell(page, "gain_margin").get_attribute("title")
    page.locator(".kitune-k-slider .noUi-handle").first.press("ArrowRight")
    wait_changed(page, "gain_margin", old)
    k2, _ = settled(page, capsys)
    assert typed < k2 < typed * 10 ** 0.02  # one notch of 0.01 in log10, snapped to the grid
    assert page.problems == []


def test_clicking_the_map_sets_theta_and_the_gain(plain_page, capsys):
    """Two clicks on the map: the lower-left one gives a smaller angle and gain than the
    upper-right one, and the numbers are kitune margins' at each."""
    page = plain_page
    canvas = page.locator(".kitune-map canvas").first
    box = canvas.bounding_box()
    got = []
    for fx, fy in ((0.35, 0.75), (0.7, 0.35)):
        old = cell(page, "gain_margin").get_attribute("title")
        page.mouse.click(box["x"] + box["width"] * fx, box["y"] + box["height"] * fy)
        wait_changed(page, "gain_margin", old)
        k, theta = settled(page, capsys)
        assert float(page.locator(".kitune-theta input").input_value()) == theta
        got.append((theta, k))
    assert got[0][0] < got[1][0] and got[0][1] < got[1][1]
    # two clicks within Bokeh's 300 ms double-tap window: the second, far from the first,
    # still sets the point (it arrives as a DoubleTap)
    page.mouse.click(box["x"] + box["width"] * 0.2, box["y"] + box["height"] * 0.8)
    page.mouse.click(box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.2)
    for _ in range(100):
        if command_gain(page)[1] > got[1][0]:
            break
        page.wait_for_timeout(100)
    k, theta = settled(page, capsys)
    assert theta > got[1][0] and k > got[1][1]
    assert page.problems == []


def test_tune_moves_the_gain_to_kitune_tune(plain_page, capsys):
    from playwright.sync_api import expect
    page = plain_page
    type_into(page, ".kitune-k", 0.4)
    expect(page.locator(".kitune-command textarea")).to_have_value(
        re.compile("--k-i 0.4 "), timeout=15000)
    page.locator(".kitune-tune button").click()
    expect(page.locator(".kitune-binding")).to_contain_text("binding", timeout=60000)
    code, out, _ = _cli(capsys, "tune", "--preset", PRESET, "--json")
    k, _ = command_gain(page)
    assert k == json.loads(out)["k_i"]
    expect(page.locator(".kitune-binding")).to_contain_text(
        f"binding: {json.loads(out)['binding'].replace('_', ' ')}")
    assert page.problems == []


def test_save_config_writes_a_file_kitune_show_reads(page, tmp_path, capsys):
    """The digital controller (sample time, delay, valve lag) in the page: its sampled margins
    are kitune margins' (1e-9); "save config" writes it as [controller] in a TOML that kitune
    show reads back, and a second save refuses to overwrite it."""
    from playwright.sync_api import expect
    path = tmp_path / "from-page.toml"
    type_into(page, ".kitune-ts", 0.01)
    expect(cell(page, "sampled.gain_margin")).to_be_visible(timeout=15000)
    type_into(page, ".kitune-delay", 0.015)
    type_into(page, ".kitune-valve", 0.02)
    loop = ("--sample-time", "0.01", "--integrator", "euler", "--delay", "0.015",
            "--valve-tau", "0.02")
    expect(page.locator(".kitune-command textarea")).to_have_value(
        re.compile("--valve-tau 0.02"), timeout=15000)
    k, theta = settled(page, capsys, *loop)
    sampled = _margins_point(capsys, k, theta, *loop)["sampled"]
    for key in HEADLINE[:3]:
        shown = float(cell(page, f"sampled.{key}").get_attribute("title"))
        assert shown == pytest.approx(sampled[key], rel=1e-9)
    page.locator(".kitune-save-path input").fill(str(path))
    page.locator(".kitune-save button").click()
    expect(page.locator(".kitune-file-note")).to_contain_text("wrote", timeout=15000)
    code, out, _ = _cli(capsys, "show", "--config", str(path), "--json")
    assert code == 0 and json.loads(out)["controller"] == {
        "sample_time": 0.01, "delay": 0.015, "valve_tau": 0.02, "integrator": "euler"}
    before = path.read_text()
    page.locator(".kitune-save button").click()
    expect(page.locator(".kitune-file-error")).to_contain_text("save config", timeout=15000)
    assert path.read_text() == before


def test_a_bad_value_shows_the_command_line_message(joint_page, capsys):
    """A bad k_I, then a bad value of a parameter picked from the searchable list: each
    shows kitune margins' message beside its control and leaves the numbers as they were; a
    good value then sets them to kitune margins --set's."""
    from playwright.sync_api import expect
    page = joint_page
    before = numbers(page)
    type_into(page, ".kitune-k", -1)
    code, _, err = _cli(capsys, "margins", "--preset", PRESET, "--k-i", "-1")
    message = err.strip().removeprefix("kitune margins: error: ")
    expect(page.locator(".kitune-k-error")).to_have_text(message, timeout=15000)
    assert numbers(page) == before  # the last good state stays on screen
    choose_parameter(page, "dynamics.inertia")
    type_into(page, ".kitune-key-value", -2)
    code, _, err = _cli(capsys, "margins", "--preset", PRESET, "--k-i", "0.1", "--set",
                        "dynamics.inertia=-2.0")
    message = err.strip().removeprefix("kitune margins: error: ")
    expect(page.locator(".kitune-key-error")).to_have_text(message, timeout=15000)
    assert numbers(page) == before
    # a good value: the message goes, and the numbers are kitune margins --set's
    type_into(page, ".kitune-key-value", 0.06)
    expect(page.locator(".kitune-key-error")).to_have_text("", timeout=15000)
    settled(page, capsys, "--set", "dynamics.inertia=0.06")


def test_an_infeasible_tune_shows_kitune_tunes_message(joint_page, capsys):
    """A damping no gain reaches, set from the parameter list: "tune" shows kitune tune's
    own message for the page's joint under its button, the progress bar goes, and the gain
    stays where it was."""
    from playwright.sync_api import expect
    page = joint_page
    k_before = command_gain(page)[0]
    choose_parameter(page, "tuning.damping_min")
    type_into(page, ".kitune-key-value", 0.9)
    expect(page.locator(".kitune-command textarea")).to_have_value(
        re.compile("tuning.damping_min=0.9"), timeout=15000)
    options = page_options(page)
    assert options[:2] == ["--preset", PRESET] and "tuning.damping_min=0.9" in options
    code, _, err = _cli(capsys, "tune", *options)
    assert code == 2
    message = err.strip().removeprefix("kitune tune: error: ")
    page.locator(".kitune-tune button").click()
    expect(page.locator(".kitune-tune-error")).to_have_text(message, timeout=60000)
    expect(page.locator("progress.kitune-progress")).to_be_hidden()
    assert command_gain(page)[0] == k_before


def test_payload_copy_command_and_export_report(page, tmp_path, capsys):
    """A payload changes the numbers to kitune margins --payload's; "copy command" puts the
    view's commands on the clipboard; "export report" writes the PDF of kitune report, with
    the progress bar on while it runs."""
    from playwright.sync_api import expect
    old = cell(page, "gain_margin").get_attribute("title")
    type_into(page, ".kitune-payload", 0.2)
    wait_changed(page, "gain_margin", old)
    settled(page, capsys, "--payload", "0.2")
    page.get_by_role("button", name="copy command").click()
    copied = page.evaluate("navigator.clipboard.readText()")
    assert copied == page.locator(".kitune-command textarea").input_value()
    assert "--payload 0.2" in copied
    pdf = tmp_path / "page-report.pdf"
    page.locator(".kitune-report-path input").fill(str(pdf))
    page.locator(".kitune-report button").click()
    expect(page.locator(".kitune-progress").first).to_be_visible(timeout=5000)
    expect(page.locator(".kitune-file-note")).to_contain_text("wrote", timeout=120000)
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert page.problems == []


def test_without_panel_the_command_says_how_to_install_it(capsys, monkeypatch):
    """No Panel: kitune explore exits 2 with the extra to install, before serving anything."""
    import sys
    monkeypatch.setitem(sys.modules, "panel", None)  # import panel raises ImportError
    code, out, err = _cli(capsys, "explore", "--preset", PRESET, "--no-browser")
    assert code == 2 and out == ""
    assert err.strip() == ("kitune explore: error: kitune explore needs Panel: pip install "
                           "'kitune[explore]'")
