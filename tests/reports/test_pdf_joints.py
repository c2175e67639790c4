"""Reports of other joints: the other presets, a mounted joint with a payload, random joints
and one with every optional section; each read back, and every page's layout checked."""

from hypothesis import HealthCheck, example, given, settings

from kitune.reports.cli import main
from tests.reports.report_checks import assert_pages_fit, read_pdf, report_and_study
from tests.strategies import actuators


def test_report_of_fig4_without_simulations(tmp_path, monkeypatch):
    """The other paper preset, --no-simulation: no simulated page, every page fits (the rig's
    report, with its simulations, is test_pdf's)."""
    path = tmp_path / "r.pdf"
    study, drawn = report_and_study(["-o", str(path), "--quiet", "--preset", "bonnaud2015-fig4",
                                     "--no-simulation"], monkeypatch)
    _, pages = read_pdf(path)
    assert len(pages) >= 9 and "Simulated" not in " ".join(pages)
    assert_pages_fit(study, drawn)


def test_report_mounted_at_90_deg_with_payload(tmp_path):
    cfg = tmp_path / "m90.toml"
    cfg.write_text('preset = "bonnaud2015-fig6"\n[dynamics]\nmount_deg = 90.0\n'
                   '[payload]\nmass_max = 0.4\ndistance = 0.474\n')
    path = tmp_path / "r.pdf"
    assert main(["report", "--config", str(cfg), "-o", str(path), "--quiet",
                 "--no-simulation"]) == 0  # the summary and the payload map are what it reads
    _, pages = read_pdf(path)
    summary = pages[0].replace("\n", " ")
    # gravity beats the muscles below 74 deg: the preset's range is fitted, and the summary
    # says so, rather than failing on a 20 deg the user never wrote
    assert "tuning.theta_min_deg=20 deg (from the preset)" in summary
    assert "Safe integral gain" in summary
    assert "Stability map: angle and tip payload" in " ".join(pages)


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
