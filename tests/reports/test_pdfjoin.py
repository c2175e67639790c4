"""Joining matplotlib's PDF files (the report's two halves): every page in the order asked,
with its text, fonts and images as in its own file; read back by pypdf in strict mode."""

import io

import numpy as np
import pytest
from pypdf import PdfReader

from kitune.reports.pdfjoin import join_pdfs


def _pdf(texts, image=False):
    """A PdfPages file, one page per text (the text in glyphs of its own font subset)."""
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure
    buf = io.BytesIO()
    with PdfPages(buf, metadata={"Title": f"file {texts[0]}", "Creator": "kitune test"}) as pdf:
        for text in texts:
            fig = Figure(figsize=(4, 3))
            ax = fig.add_subplot()
            ax.plot([0, 1], [0, 1], label=text)
            ax.set_title(text)
            if image:
                ax.imshow(np.arange(12.0).reshape(3, 4))
            pdf.savefig(fig)
    return buf.getvalue()


def _pages(data):
    reader = PdfReader(io.BytesIO(data), strict=True)
    return reader, [page.extract_text() for page in reader.pages]


def test_pages_in_the_order_asked_with_their_text_fonts_and_images():
    a = _pdf(["alpha one", "gamma three"])
    b = _pdf(["Beta Two ∑", "delta FOUR"], image=True)
    joined = join_pdfs([a, b], [(0, 0), (1, 0), (0, 1), (1, 1)])
    reader, texts = _pages(joined)
    titles = ["alpha one", "Beta Two ∑", "gamma three", "delta FOUR"]
    assert len(texts) == 4 and all(t in text for t, text in zip(titles, texts))
    assert reader.metadata.title == "file alpha one"  # the first file's information
    assert joined.rstrip().endswith(b"%%EOF") and b"/Creator (kitune test)" in joined[-4000:]
    for k, j in ((1, 0), (3, 1)):  # the second file's images, byte for byte
        original = PdfReader(io.BytesIO(b), strict=True).pages[j].images
        assert [im.data for im in reader.pages[k].images] == [im.data for im in original]


def test_one_file_joins_to_its_own_pages():
    a = _pdf(["only", "two"])
    assert _pages(join_pdfs([a], [(0, 1), (0, 0)]))[1][0].count("two") == 1


@pytest.mark.parametrize("order", [[(0, 0), (1, 0)], [(0, 0), (0, 0), (1, 0), (1, 1)],
                                   [(0, 0), (1, 0), (1, 1), (1, 2)]])
def test_an_order_that_misses_or_repeats_a_page_is_refused(order):
    with pytest.raises(ValueError, match="every page of every file once"):
        join_pdfs([_pdf(["a"]), _pdf(["b", "c"])], order)
