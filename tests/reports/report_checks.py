"""Checks the report tests share: reading a PDF back, running `kitune report` and keeping the
study it computed, the layout of every page, and a write on a full disk."""

import errno
import os

from pypdf import PdfReader

from kitune.reports.cli import main


def read_pdf(path):
    reader = PdfReader(str(path))
    return reader, [page.extract_text() for page in reader.pages]


def overlap(a, b, tol=1.0):
    """Whether two display boxes overlap by more than ``tol`` pixels."""
    return a.x0 < b.x1 - tol and b.x0 < a.x1 - tol and a.y0 < b.y1 - tol and b.y0 < a.y1 - tol


def assert_pages_fit(study, pages=None):
    """Every page of the report of ``study``: its page texts (title, caption, listing, notes,
    footer) inside the page, apart from one another and off every plot (matplotlib's rendered
    extents); no page without its content (at least a plot or a listing); every parameter of
    the actuator named in the page-1 listing. ``pages``: the report's pages as it wrote them
    (``report_and_study``; their figures drawn, with the page numbers), else built here."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from kitune.reports.pdf import build_report
    if pages is None:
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
                assert not overlap(box, box2), (where, name, other)
            for plot in plots:
                assert not overlap(box, plot), (where, name, "on a plot")
    listing = "\n".join(t.get_text() for t in pages[0].figure.texts)
    for section, values in study.params.to_dict().items():
        if section != "name":
            for key in values:
                assert f"\n{key} " in listing or f"# {key} " in listing, (section, key)


def report_and_study(argv, mp):
    """``kitune report ARGV`` run: the study it computed and the pages it wrote, drawn in this
    process (for the layout tests, which would otherwise compute and draw them again)."""
    from kitune.reports import pdf
    from kitune.tuning import studies
    seen, written = [], []
    real_study, real_write = studies.compute_study, pdf.write_report

    def capture(*args, **kwargs):
        seen.append(real_study(*args, **kwargs))
        return seen[-1]

    def write_here(path, pages, **kwargs):
        written.extend(pages)
        return real_write(path, pages, **{**kwargs, "workers": 1})
    mp.setattr(studies, "compute_study", capture)
    mp.setattr(pdf, "write_report", write_here)
    assert main(["report", *argv]) == 0
    mp.setattr(studies, "compute_study", real_study)
    mp.setattr(pdf, "write_report", real_write)
    return seen[0], written


def assert_full_disk(capsys, monkeypatch, argv, target, older):
    """``kitune ARGV`` writing ``target`` on a full disk (``os.replace`` fails with ENOSPC):
    exit 2 naming it, the older result kitune wrote there unchanged, nothing else in its
    folder."""
    from kitune.reports import export
    target.write_bytes(older)  # a result kitune wrote: it may be replaced

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(export.os, "replace", full)
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert f"cannot write {target}: No space left on device" in err
    assert "existing file is unchanged" in err and len(err.strip().splitlines()) == 1
    assert target.read_bytes() == older
    assert sorted(p.name for p in target.parent.iterdir()) == [target.name]
