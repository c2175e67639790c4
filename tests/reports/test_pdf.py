"""The PDF report, read back: pages, sections, the tuned gain, reproducibility, safety."""

import contextlib
import io
import json
import os

import pytest
from hypothesis import HealthCheck, example, given, settings
from pypdf import PdfReader

from kitune.reports.cli import main
from kitune.reports.pdf import SECTIONS
from tests.strategies import actuators


def _text(path):
    reader = PdfReader(str(path))
    return reader, [page.extract_text() for page in reader.pages]


def _overlap(a, b, tol=1.0):
    return a.x0 < b.x1 - tol and b.x0 < a.x1 - tol and a.y0 < b.y1 - tol and b.y0 < a.y1 - tol


def assert_pages_fit(study):
    """Every page of the report of ``study``: its page texts (title, caption, listing, notes,
    footer) inside the page, apart from one another and off every plot (matplotlib's rendered
    extents); no page without its content (at least a plot or a listing); every parameter of
    the actuator named in the page-1 listing."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from kitune.reports.pdf import build_report
    pages = build_report(study, version="test")
    for k, page in enumerate(pages, 1):
        fig = page.figure
        renderer = FigureCanvasAgg(fig).get_renderer()
        width, height = fig.bbox.width, fig.bbox.height
        texts = [(t.get_text()[:40], t.get_window_extent(renderer)) for t in fig.texts
                 if t.get_text().strip()]
        plots = [ax.get_tightbbox(renderer) for ax in fig.axes if ax.get_visible() and ax.axison]
        where = f"page {k} ({page.title})"
        assert plots or len(texts) > 3, f"{where} has no content"
        for i, (name, box) in enumerate(texts):
            assert -1 <= box.x0 and box.x1 <= width + 1 and -1 <= box.y0 and \
                box.y1 <= height + 1, (where, name, "off the page")
            for other, box2 in texts[i + 1:]:
                assert not _overlap(box, box2), (where, name, other)
            for plot in plots:
                assert not _overlap(box, plot), (where, name, "on a plot")
    listing = "\n".join(t.get_text() for t in pages[0].figure.texts)
    for section, values in study.params.to_dict().items():
        if section != "name":
            for key in values:
                assert f"\n{key} " in listing or f"# {key} " in listing, (section, key)


def _report(argv, mp):
    """``kitune report ARGV`` run, and the study it computed (for the page-1 layout tests, which
    would otherwise compute the same study again)."""
    from kitune.tuning import studies
    seen = []
    real = studies.compute_study

    def capture(*args, **kwargs):
        seen.append(real(*args, **kwargs))
        return seen[-1]
    mp.setattr(studies, "compute_study", capture)
    assert main(["report", *argv]) == 0
    mp.setattr(studies, "compute_study", real)
    return seen[0]


@pytest.fixture(scope="module")
def epoch_reports(tmp_path_factory):
    """The default report built twice with SOURCE_DATE_EPOCH set: (a, b, stdout, stderr of a,
    the study of a).

    Every test of the default report reads these two builds, so the suite builds it twice."""
    folder = tmp_path_factory.mktemp("report")
    a, b = folder / "a.pdf", folder / "b.pdf"
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            study = _report(["-o", str(a)], mp)  # with its progress lines
        assert main(["report", "-o", str(b), "--quiet"]) == 0
    return a, b, out.getvalue(), err.getvalue(), study


#: The rig with the longest summary and listing: a sampled controller with delay and valve lag.
RIG_SAMPLED = ('preset = "bonnaud2015-rig"\n\n[controller]\nsample_time = 0.05\ndelay = 0.02\n'
               'valve_tau = 0.02\n')


@pytest.fixture(scope="module")
def rig_sampled_report(tmp_path_factory):
    """The rig's report with a sampled controller configured (no simulations): (the PDF, the
    config file, the study)."""
    folder = tmp_path_factory.mktemp("rig")
    config, path = folder / "joint.toml", folder / "sampled.pdf"
    config.write_text(RIG_SAMPLED)
    with pytest.MonkeyPatch.context() as mp:
        study = _report(["--config", str(config), "-o", str(path), "--quiet",
                         "--no-simulation"], mp)
    return path, config, study


@pytest.fixture(scope="module")
def default_report(epoch_reports):
    return epoch_reports[0]


def test_default_report_pages_and_sections(default_report):
    reader, pages = _text(default_report)
    # the default preset has a payload range: every page but the paper's two, which need a
    # pressure scale
    expected = [s for s in SECTIONS if not s.startswith("The paper")]
    assert len(pages) == len(expected)
    assert "The paper against the model" not in " ".join(pages)
    for title, text in zip(expected, pages):
        assert title in text.replace("\n", " ")
    # the certificate page: the requirements' proven bounds and the certified steps
    cert = pages[-2].replace("\n", " ")
    assert "Certificate" in cert and "gain margin" in cert and "certified" in cert
    assert "certified step from rest" in cert
    # the digital controller's page: the safe gain against Ts and the delay
    last = pages[-1].replace("\n", " ")
    assert "sample time Ts" in last and "transport delay" in last
    assert "The safe gain moves by more than 1 % from Ts" in last
    for k, text in enumerate(pages, 1):
        assert f"page {k} of {len(pages)}" in text
    meta = reader.metadata
    assert meta.title == "kitune report: bonnaud2015-fig6"
    assert meta.subject and meta.creator.startswith("kitune")


def test_report_gain_equals_tune(default_report, capsys):
    _, pages = _text(default_report)
    assert main(["tune", "--json"]) == 0
    k_i = json.loads(capsys.readouterr().out)["k_i"]
    assert f"k_I = {k_i:.4g} 1/(rad s)" in pages[0].replace("\n", " ")


@pytest.mark.parametrize("argv", [
    ["--preset", "bonnaud2015-fig4", "--no-simulation"],
    ["--preset", "bonnaud2015-rig", "--no-simulation"],
])
def test_report_for_other_presets(tmp_path, monkeypatch, argv):
    path = tmp_path / "r.pdf"
    study = _report(["-o", str(path), "--quiet", *argv], monkeypatch)
    _, pages = _text(path)
    assert len(pages) >= 9 and "Simulated" not in " ".join(pages)
    assert_pages_fit(study)


def test_the_rig_report_sets_the_paper_against_the_model(tmp_path, model, monkeypatch):
    """With a pressure scale the report ends with the claims table (over two pages) and the
    experiments replayed at the paper's gains; the table says what paper_comparison says; every
    page fits."""
    from kitune.symbolic import preset
    from kitune.tuning.studies import paper_comparison
    path = tmp_path / "rig.pdf"
    study = _report(["-o", str(path), "--quiet", "--preset", "bonnaud2015-rig"], monkeypatch)
    assert_pages_fit(study)
    _, pages = _text(path)
    assert pages[-5].startswith("The paper against the model\n")
    assert pages[-4].startswith("The paper against the model (continued)\n")
    assert "The paper's experiments at its gains" in pages[-3]
    assert "Certificate" in pages[-2] and "proven" in pages[-2]
    assert "The loop on a digital controller" in pages[-1]
    table = " ".join(pages[-5:-3])
    comparison = paper_comparison(model, preset("bonnaud2015-rig"))
    disagreeing = sum(not c.agrees for c in comparison.claims)
    assert table.split().count("NO") == disagreeing == 7
    assert "k_I ×586" in table and "dynamics.viscous ×938" in table


def test_report_mounted_at_90_deg_with_payload(tmp_path):
    cfg = tmp_path / "m90.toml"
    cfg.write_text('preset = "bonnaud2015-fig6"\n[dynamics]\nmount_deg = 90.0\n'
                   '[payload]\nmass_max = 0.4\ndistance = 0.474\n')
    path = tmp_path / "r.pdf"
    assert main(["report", "--config", str(cfg), "-o", str(path), "--quiet",
                 "--no-simulation"]) == 0  # the summary and the payload map are what it reads
    _, pages = _text(path)
    summary = pages[0].replace("\n", " ")
    # gravity beats the muscles below 74 deg: the preset's range is fitted, and the summary
    # says so, rather than failing on a 20 deg the user never wrote
    assert "tuning.theta_min_deg=20 deg (from the preset)" in summary
    assert "Safe integral gain" in summary
    assert "Stability map: angle and tip payload" in " ".join(pages)


def test_source_date_epoch_makes_identical_files(epoch_reports):
    a, b, *_ = epoch_reports
    assert a.read_bytes() == b.read_bytes()
    assert "2023-11-14" in _text(a)[1][0]  # the date printed comes from the epoch too


def test_failure_leaves_existing_report_untouched(tmp_path, monkeypatch, capsys):
    from kitune.reports import figures
    path = tmp_path / "report.pdf"
    older = b"%PDF-1.4 an older report\n<< /Creator (kitune 0.1.0) >>\n"  # one kitune wrote
    path.write_bytes(older)
    monkeypatch.chdir(tmp_path)

    def broken(*args, **kwargs):
        raise RuntimeError("injected drawing failure")
    monkeypatch.setattr(figures, "plot_root_loci", broken)
    assert main(["report", "--quiet", "--no-simulation"]) == 1
    assert "injected drawing failure" in capsys.readouterr().err
    assert path.read_bytes() == older
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.pdf"]


@pytest.mark.parametrize("extra, match", [
    (["--set", "geometry.b=-0.07"], "geometry.b=-0.07 m must be positive"),
    (["--set", "dynamics.visc=1"], "did you mean 'viscous'"),
])
def test_bad_config_writes_nothing(tmp_path, monkeypatch, capsys, extra, match):
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--quiet", *extra]) == 2
    captured = capsys.readouterr()
    assert match in captured.err and captured.out == ""
    assert list(tmp_path.iterdir()) == []


def test_progress_lines_go_to_stderr(epoch_reports):
    path, _, out, err, _ = epoch_reports
    assert out.strip() == str(path) and "tuning the integral gain" in err
    assert "simulating the paper's experiments" in err and "writing 14 pages" in err
    assert "certifying the gain" in err
    assert os.path.getsize(path) > 10000


def test_sampling_page_follows_the_sampled_tuning(model):
    """The page's curve is sampled_gain's on the same grid: at Ts = 1e-6 of the slowest time
    constant the gain is the continuous one to 1e-3, and the ratios fall for long Ts on the
    default preset (its slow poles near 0.002 1/s: sampling costs gain); a configured controller
    gets its own gain on the full grid."""
    from kitune.symbolic import Controller, preset
    from kitune.tuning.design import choose_integral_gain, tuning_domain
    from kitune.tuning.sampled import sampled_gain
    from kitune.tuning.design import Requirements
    from kitune.tuning.studies import SAMPLING_GRID, sampling_study
    params = preset()
    domain, req = tuning_domain(params), Requirements.from_params(params)
    tuned = choose_integral_gain(model, params, domain, req)
    got = sampling_study(model, params, domain, req, tuned, Controller(1.0))
    assert got.ratio_ts[0] == pytest.approx(1.0, abs=1e-3)
    assert got.ratio_ts[-1] < 0.1 and got.matters_at is not None
    j = 8
    again = sampled_gain(model, params, domain, req, tuned.k_i,
                         sample_time=got.sample_times[j], n_theta=SAMPLING_GRID[0],
                         n_load=SAMPLING_GRID[1])
    assert got.ratio_ts[j] == pytest.approx(again.k_i / tuned.k_i, rel=1e-12)
    full = sampled_gain(model, params, domain, req, tuned.k_i, sample_time=1.0)
    assert got.configured.k_i == pytest.approx(full.k_i, rel=1e-12)
    assert got.configured.k_i / tuned.k_i == pytest.approx(0.9692, abs=1e-4)


def test_report_with_a_sampled_controller(rig_sampled_report):
    """A [controller] section: the last page gives the configured loop's safe gain, the one
    kitune tune gives for the same config on the same grid."""
    path, config, _ = rig_sampled_report
    _, pages = _text(path)
    last = pages[-1].replace("\n", " ")
    assert "The configured controller (Ts = 0.05 s, euler, delay 0.02 s" in last
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["tune", "--json", "--config", str(config)]) == 0
    k = json.loads(out.getvalue())["sampled"]["k_i"]
    assert f"needs k_I = {k:.4g} 1/(rad s)" in last


@pytest.mark.parametrize("which", ["rig-sampled", "fig6"])
def test_the_first_page_fits(request, which):
    """The summary, the heading and the parameter listing of page 1 do not overlap and stay on
    the page above the footer (matplotlib's rendered text extents), and the listing names every
    section of the config (the [controller] one included) — the rig with a sampled controller
    has the longest summary and listing. The studies are the reports' own (the fixtures')."""
    from kitune.reports.pdf import _title_page
    study = (request.getfixturevalue("rig_sampled_report")[2] if which == "rig-sampled" else
             request.getfixturevalue("epoch_reports")[4])
    params = study.params
    assert params.controller.sampled == (which == "rig-sampled")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = _title_page(study, version="test").figure
    renderer = FigureCanvasAgg(fig).get_renderer()
    boxes = [t.get_window_extent(renderer) for t in fig.texts]
    width, height = fig.bbox.width, fig.bbox.height
    for b in boxes:
        assert 0 <= b.x0 and b.x1 <= width and b.y0 >= 0.05 * height and b.y1 <= height, b
    body = boxes[2:]  # the summary, the heading, the listing's column(s)
    for upper, lower in zip(body[:2], body[1:3]):
        assert upper.y0 >= lower.y1, (upper, lower)
    listing = "\n".join(t.get_text() for t in fig.texts[4:])
    for section in params.to_dict():
        if section != "name":
            assert f"[{section}]" in listing, section


@pytest.mark.parametrize("which", ["rig-sampled", "fig6"])
def test_every_page_fits(request, which):
    """The default report (with its simulations) and the rig's with a sampled controller:
    every page's texts on the page, apart and off the plots; every parameter listed."""
    study = (request.getfixturevalue("rig_sampled_report")[2] if which == "rig-sampled" else
             request.getfixturevalue("epoch_reports")[4])
    assert_pages_fit(study)


_EVERYTHING = ('preset = "bonnaud2015-fig6"\n[geometry]\nh_a = 0.02\nh_b = 0.015\n'
               '[biceps]\nlaw = "mckibben"\nr0 = 0.008\nalpha0_deg = 23.0\nviscous = 100.0\n'
               '[triceps]\ncount = 2\n[pressure]\np_max_bar = 4.0\nmode = "co-contraction"\n'
               'p0_bar = 1.5\n[dynamics]\nmount_deg = 45.0\n[payload]\nmass_max = 0.3\n'
               '[controller]\nsample_time = 0.02\ndelay = 0.03\nvalve_tau = 0.02\n')


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(actuators())
@example(None)
def test_every_page_fits_for_any_joint(tmp_path_factory, params):
    """Random valid joints, and one with every optional section (offsets, a McKibben muscle,
    co-contraction, a mount, a payload, a sampled controller with delay and valve lag): every
    page of the report fits (no simulations: their pages are figures like the others)."""
    from kitune.symbolic import build_actuator_model, load_config
    from kitune.tuning.studies import compute_study
    if params is None:
        path = tmp_path_factory.mktemp("joint") / "everything.toml"
        path.write_text(_EVERYTHING)
        params = load_config(path)
    study = compute_study(build_actuator_model(), params, simulate=False,
                          controller=params.controller if params.controller.sampled else None)
    assert_pages_fit(study)
