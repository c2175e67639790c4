"""Join PDF files written by matplotlib's ``PdfPages`` into one, their pages in any order.

A report's pages are drawn into two files (by two processes where the machine has the cores)
and joined here: the first file's objects keep their numbers, the others' are numbered after
them (the references in their dictionaries with them; stream data is copied byte for byte),
one page tree lists every page in the order asked, and a new cross-reference table ends the
file, the document information last, as matplotlib places it. It reads what matplotlib
writes: objects with uncompressed dictionaries, a classic cross-reference table, a trailer
naming the catalog and the document information.
"""

import re

__all__ = ["join_pdfs"]

#: An indirect reference ``N 0 R`` (not inside a name or a number).
_REF = re.compile(rb"(?<![\w./])(\d+) 0 R(?![\w])")
#: Where an object's dictionary ends and its stream data begins.
_STREAM = b">>\nstream\n"


class _Pdf:
    """One file: its header, objects by number, catalog, document information, page tree and
    its pages (object numbers, in order)."""

    def __init__(self, data):
        start = int(re.search(rb"startxref\s+(\d+)\s+%%EOF\s*$", data).group(1))
        table, _, trailer = data[start:].partition(b"trailer")
        lines = table.split(b"\n")
        first, count = (int(v) for v in lines[1].split())
        offsets = {}
        for number, line in enumerate(lines[2:2 + count], start=first):
            offset, _, kind = line.split()[:3]
            if kind == b"n":
                offsets[number] = int(offset)
        bounds = sorted(offsets.values()) + [start]
        end = dict(zip(bounds, bounds[1:]))
        self.header = data[:bounds[0]]
        self.objects = {n: data[o:end[o]] for n, o in offsets.items()}
        self.root, self.info = _ref(trailer, b"Root"), _ref(trailer, b"Info")
        self.tree = _ref(self.objects[self.root], b"Pages")
        kids = re.search(rb"/Kids\s*\[(.*?)\]", self.objects[self.tree], re.S).group(1)
        self.pages = [int(k) for k in _REF.findall(kids)]


def _ref(text, key):
    return int(re.search(rb"/" + key + rb"\s+(\d+) 0 R", text).group(1))


def _renumbered(obj, new):
    """An object's bytes under the numbers ``new`` (old -> new), its own and those its
    dictionary refers to; stream data untouched."""
    header, _, rest = obj.partition(b" 0 obj")
    body, sep, stream = rest.partition(_STREAM)
    body = _REF.sub(lambda m: b"%d 0 R" % new[int(m.group(1))], body)
    return b"%d 0 obj" % new[int(header)] + body + sep + stream


def join_pdfs(files, order):
    """One PDF of the pages of ``files``, in ``order``.

    Parameters
    ----------
    files : list of bytes
        PDF files as matplotlib's ``PdfPages`` writes them; the first one's catalog and
        document information (title, subject, dates) are the result's.
    order : list of (int, int)
        (file index, page index in that file) of each page of the result, in order; every
        page of every file once.

    Returns
    -------
    bytes
    """
    pdfs = [_Pdf(f) for f in files]
    base = pdfs[0]
    objects = dict(base.objects)
    pages = [base.pages]
    for pdf in pdfs[1:]:
        # its page tree becomes the first file's; catalog and information are the first's
        kept = sorted(set(pdf.objects) - {pdf.root, pdf.tree, pdf.info})
        new = {old: max(objects) + 1 + j for j, old in enumerate(kept)}
        new[pdf.tree] = base.tree
        for old in kept:
            objects[new[old]] = _renumbered(pdf.objects[old], new)
        pages.append([new[p] for p in pdf.pages])
    if sorted(order) != [(f, p) for f, ps in enumerate(pages) for p in range(len(ps))]:
        raise ValueError("order must name every page of every file once")
    kids = b" ".join(b"%d 0 R" % pages[f][p] for f, p in order)
    objects[base.tree] = (b"%d 0 obj\n<< /Type /Pages /Kids [ %s ] /Count %d >>\nendobj\n"
                          % (base.tree, kids, len(order)))
    out, offsets = bytearray(base.header), {}
    # the document information last, before the cross-reference table, as matplotlib writes
    # it (where ``export.written_by_kitune`` reads the creator)
    for n in sorted(objects, key=lambda n: (n == base.info, n)):
        offsets[n] = len(out)
        out += objects[n]
    size = max(objects) + 1
    table = bytearray(b"xref\n0 %d\n0000000000 65535 f \n" % size)
    for n in range(1, size):  # a number no object has (none in matplotlib's files): free
        table += (b"%010d 00000 n \n" % offsets[n]) if n in offsets else \
            b"0000000000 65535 f \n"
    xref = len(out)
    out += table
    out += b"trailer\n<< /Size %d /Root %d 0 R /Info %d 0 R >>\nstartxref\n%d\n%%%%EOF\n" % (
        size, base.root, base.info, xref)
    return bytes(out)
