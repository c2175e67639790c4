"""``kitune paper``: the paper's claims set against the model, at the paper's gains."""

from ...symbolic.model import build_actuator_model
from ..export import FIGURE_SUFFIXES, check_output_path, write_figure, write_json
from ..tables import format_table

__all__ = ["NAME", "HELP"]

NAME = "paper"
HELP = "the paper's claims against the model (needs pressure.p_max_bar): agrees? and why not"


def add_arguments(sub):
    """``--out``: the replayed experiments as a figure, or the comparison as JSON."""
    sub.add_argument("--out", metavar="FILE",
                     help="write the paper's experiments replayed at its gains (.png .pdf .svg) "
                     "or the comparison (.json)")


def run(args, params):
    """The table of claims, kitune's findings and the sensitivities of each disagreement."""
    from ...tuning.studies import paper_comparison
    out = None if args.out is None else check_output_path(args.out,
                                                          FIGURE_SUFFIXES + (".json",))
    result = paper_comparison(build_actuator_model(), params)
    data = result.to_dict()
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, data)
        else:
            from ..figures import plot_paper_runs
            write_figure(plot_paper_runs(result)[0].figure, out)
        data["file"] = str(out)
    rows = []
    for c in result.claims:
        rows.append([c.key, "yes" if c.agrees else "NO", c.kitune])
        if not c.agrees and c.proxy:
            rows += [["", "", f"  to agree ({c.proxy}):"]]
            rows += [["", "", f"    {line}"] for line in c.to_agree_text()]
    text = (f"{params.name}: the paper's claims (Bonnaud et al. 2015) against the model, "
            f"{data['agreeing']} of {data['of']} agree\n"
            + format_table(["claim", "agrees", "kitune"], rows, align=["<", "<", "<"])
            + "".join(f"\nnote: {n}" for n in result.notes)
            + "\nthe claims in full: kitune paper --json, or the report's pages")
    if out is not None:
        text += f"\nwrote {out}"
    return data, text
