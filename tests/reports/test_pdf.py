"""The PDF report, read back: pages, sections, the tuned gain, reproducibility, safety."""

import contextlib
import io
import json
import os

import pytest

from kitune.reports.cli import main
from kitune.reports.pdf import SECTIONS
from tests.reports.report_checks import (assert_full_disk, assert_pages_fit, read_pdf,
                                         report_and_study)


@pytest.fixture(scope="module")
def epoch_reports(tmp_path_factory):
    """The default report built twice with SOURCE_DATE_EPOCH set: (a, b, stdout, stderr of a,
    the study of a, the pages of a as drawn); a computed in this process alone, b shared with a
    forked second process (as the command is where it runs no other thread; a test worker runs
    one).

    Every test of the default report reads these two builds, so the suite builds it twice."""
    folder = tmp_path_factory.mktemp("report")
    a, b = folder / "a.pdf", folder / "b.pdf"
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
        mp.setattr("kitune.tuning.studies.default_workers", lambda: 1)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            study, drawn = report_and_study(["-o", str(a)], mp)  # with its progress lines
        mp.setattr("kitune.tuning.studies.default_workers", lambda: 2)
        assert main(["report", "-o", str(b), "--quiet"]) == 0
    return a, b, out.getvalue(), err.getvalue(), study, drawn


#: The rig with the longest summary and listing: a sampled controller with delay and valve lag
#: (as ``benchmarks/bench_report.py`` times it; a delay of a fraction of a period is in
#: test_pdf_joints' joint with every optional section).
RIG_SAMPLED = ('preset = "bonnaud2015-rig"\n\n[controller]\nsample_time = 0.01\ndelay = 0.01\n'
               'valve_tau = 0.02\n')


@pytest.fixture(scope="module")
def rig_sampled_report(tmp_path_factory):
    """The rig's report with a sampled controller configured, computed on two processes (the
    paper's claims in a third, beside the tuning): (the PDF, the config file, the study, its
    pages as drawn)."""
    folder = tmp_path_factory.mktemp("rig")
    config, path = folder / "joint.toml", folder / "sampled.pdf"
    config.write_text(RIG_SAMPLED)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("kitune.tuning.studies.default_workers", lambda: 2)
        study, drawn = report_and_study(["--config", str(config), "-o", str(path), "--quiet"],
                                        mp)
    return path, config, study, drawn


@pytest.fixture(scope="module")
def default_report(epoch_reports):
    return epoch_reports[0]


def test_default_report_pages_and_sections(default_report):
    reader, pages = read_pdf(default_report)
    # the default preset has a payload range: every page but the paper's two, which need a
    # pressure scale, and the friction page (it has no dry friction)
    expected = [s for s in SECTIONS if not s.startswith(("The paper", "Dry friction"))]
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
    _, pages = read_pdf(default_report)
    assert main(["tune", "--json"]) == 0
    k_i = json.loads(capsys.readouterr().out)["k_i"]
    assert f"k_I = {k_i:.4g} 1/(rad s)" in pages[0].replace("\n", " ")


def test_source_date_epoch_makes_identical_files_on_one_process_or_two(epoch_reports):
    a, b, *_ = epoch_reports
    assert a.read_bytes() == b.read_bytes()
    assert "2023-11-14" in read_pdf(a)[1][0]  # the date printed comes from the epoch too


def test_the_pages_are_split_in_two_halves_of_about_equal_drawing_time():
    """Every page in one half, each half in page order, and the halves' drawing times (the
    measured ones the split uses) apart by no more than the longest page's: the rig's pages
    by count would be 2.03 s against 1.36 s."""
    from kitune.reports.pdf import _DRAW_SECONDS, _halves

    class Page:
        def __init__(self, title):
            self.title = title
    rig = [Page(t) for t in SECTIONS[:13] + SECTIONS[12:16]]  # the claims over two pages
    halves = _halves(rig)
    assert sorted(halves[0] + halves[1]) == list(range(len(rig)))
    assert all(h == sorted(h) for h in halves)
    times = [sum(_DRAW_SECONDS[rig[k].title] for k in h) for h in halves]
    assert abs(times[0] - times[1]) <= max(_DRAW_SECONDS.values())
    assert abs(times[0] - times[1]) < 0.1
    assert _halves(rig[:1]) == [[0]]


def test_failure_leaves_existing_report_untouched(tmp_path, monkeypatch, capsys, epoch_reports):
    """A page that fails to draw: exit 1 with the error, the older file as it was and nothing
    else written (the study is the default report's, from the fixture: the failure is in the
    writing)."""
    from kitune.reports import figures
    from kitune.tuning import studies
    path = tmp_path / "report.pdf"
    older = b"%PDF-1.4 an older report\n<< /Creator (kitune 0.1.0) >>\n"  # one kitune wrote
    path.write_bytes(older)
    monkeypatch.chdir(tmp_path)

    def broken(*args, **kwargs):
        raise RuntimeError("injected drawing failure")
    monkeypatch.setattr(figures, "plot_root_loci", broken)
    monkeypatch.setattr(studies, "compute_study", lambda *args, **kwargs: epoch_reports[4])
    assert main(["report", "--quiet"]) == 1
    assert "injected drawing failure" in capsys.readouterr().err
    assert path.read_bytes() == older
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.pdf"]


def test_a_full_disk_leaves_the_older_report_as_it_was(tmp_path, monkeypatch, capsys,
                                                      epoch_reports):
    """ENOSPC when the drawn report replaces the file: exit 2 naming it, the older report
    unchanged, neither the pages' temporary folder nor the temporary file left (the study is
    the fixture's: the failure is in the writing)."""
    from kitune.tuning import studies
    monkeypatch.setattr(studies, "compute_study", lambda *args, **kwargs: epoch_reports[4])
    target = tmp_path / "r.pdf"
    assert_full_disk(capsys, monkeypatch, ["report", "--quiet", "-o", str(target)], target,
                     b"%PDF-1.4\n% an older result\n<< /Creator (kitune 0.1.0) >>\n")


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
    path, _, out, err, *_ = epoch_reports
    assert out.strip() == str(path) and "tuning the integral gain" in err
    assert "simulating the paper's experiments" in err and "writing 14 pages" in err
    assert "certifying the gain" in err
    assert os.path.getsize(path) > 10000


def test_sampling_page_follows_the_sampled_tuning(model, epoch_reports):
    """The page's curve is sampled_gain's on the same grid: at Ts = 1e-6 of the slowest time
    constant the gain is the continuous one to 1e-3, and the ratios fall for long Ts on the
    default preset (its slow poles near 0.002 1/s: sampling costs gain); a configured controller
    gets its own gain on the full grid. The delays reach 0.8 x the continuous delay margin
    (the default report's), or stop at 40 samples of the configured Ts = 1 s, short of it,
    and the page says so."""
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
    assert got.delays_capped and got.delays[-1] == 40.0 < 0.8 * got.delay_margin_s
    free = epoch_reports[4].sampling
    assert not free.delays_capped
    assert free.delays[-1] == pytest.approx(0.8 * free.delay_margin_s, rel=1e-12)
    _, pages = read_pdf(epoch_reports[0])
    assert "The delays stop" not in " ".join(pages)


def test_the_rig_report_sets_the_paper_against_the_model(rig_sampled_report, model):
    """With a pressure scale the report ends with the claims table (over two pages), the
    experiments replayed at the paper's gains, the certificate and the digital loop; the table
    says what paper_comparison says, computed here on one process (the report's in a process
    of its own)."""
    from kitune.symbolic import preset
    from kitune.tuning.studies import paper_comparison
    _, pages = read_pdf(rig_sampled_report[0])
    assert pages[-5].startswith("The paper against the model\n")
    assert pages[-4].startswith("The paper against the model (continued)\n")
    assert "The paper's experiments at its gains" in pages[-3]
    assert "Certificate" in pages[-2] and "proven" in pages[-2]
    assert "The loop on a digital controller" in pages[-1]
    table = " ".join(pages[-5:-3])
    comparison = paper_comparison(model, preset("bonnaud2015-rig"))
    disagreeing = sum(not c.agrees for c in comparison.claims)
    assert table.split().count("NO") == disagreeing == 9
    assert "k_I ×586" in table and "dynamics.viscous ×938" in table


def test_report_with_a_sampled_controller(rig_sampled_report):
    """A [controller] section: the last page gives the configured loop's safe gain, the one
    kitune tune gives for the same config on the same grid."""
    path, config, *_ = rig_sampled_report
    _, pages = read_pdf(path)
    last = pages[-1].replace("\n", " ")
    assert "The configured controller (Ts = 0.01 s, euler, delay 0.01 s" in last
    # 40 samples of 10 ms, short of the worst case's 2.6 s
    assert "The delays stop at 40 samples (0.4 s;" in last and "2.6 s." in last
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
    """The default report and the rig's with a sampled controller (each with its simulations),
    as they were written: every page's texts on the page, apart and off the plots; every parameter
    listed."""
    report = (request.getfixturevalue("rig_sampled_report") if which == "rig-sampled" else
              request.getfixturevalue("epoch_reports"))
    assert_pages_fit(*report[-2:])


def test_the_friction_page_draws_the_hunting_map(model, monkeypatch):
    """With dry friction the report's study has the hunting map at the safe gain and below it
    (each point as hunting_point gives it), and its page says where it hunts; here at two
    gains and two angles (the report's three by three takes twice as long)."""
    import math
    import types
    from kitune.reports.pdf import _friction_page
    from kitune.symbolic import apply_overrides, preset
    from kitune.tuning.design import Requirements, choose_integral_gain, tuning_domain
    from kitune.tuning.hunting import hunting_point
    from kitune.tuning.studies._study import _hunting
    params = apply_overrides(preset(), ["dynamics.viscous=0.5", "dynamics.coulomb=0.05",
                                        "dynamics.stiction=0.12", "dynamics.stribeck_speed=0.02",
                                        "biceps.dry_friction=2", "triceps.dry_friction=1"])
    from kitune.tuning.studies import _study
    monkeypatch.setattr(_study, "REPORT_HUNTING", ((0.25, 1.0), 2))
    domain = tuning_domain(params)
    k_i = choose_integral_gain(model, params, domain, Requirements.from_params(params)).k_i
    part = _hunting(lambda text: None, model, params, domain, k_i, True)
    assert part.k_i == (k_i / 4, k_i) and len(part.points) == 4
    point = part.points[-2]
    again = hunting_point(model, params, k_i, math.radians(point.theta_d_deg),
                          step_deg=point.step_deg)
    assert point.hunts == again.hunts and point.amplitude_deg == again.amplitude_deg
    fig = _friction_page(types.SimpleNamespace(params=params), part)
    caption = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert "At the safe gain the joint hunts at" in caption and "Karnopp" in caption
