"""The README and the guide stay true: the guide's Python example and configs run as written,
the README names every command and its short tour runs, command by command."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


GUIDE = ROOT / "docs" / "guide.md"


def test_guide_python_example_runs():
    text = GUIDE.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    namespace = {}
    exec(compile(blocks[0], "guide.md", "exec"), namespace)  # noqa: S102 - our own docs
    assert namespace["res"].verified.all_met
    assert namespace["out"]["k_lim"].min() > 0
    import control as ct
    loop = namespace["loop"]
    gm, pm, *_ = ct.stability_margins(loop.loop)  # the loop the README hands over is the one tuned
    assert gm >= 2.0 * (1 - 1e-9) and pm >= 30.0 - 1e-6
    assert loop.to_dict()["num"] == [loop.k_i * loop.b0]


def test_readme_commands_exist():
    from kitune.reports.cli import COMMAND_NAMES
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for name in COMMAND_NAMES:
        assert f"`kitune {name}" in text, name


def test_guide_configs_load(tmp_path):
    """Every TOML block of the guide is a config kitune reads."""
    from kitune.symbolic import load_config
    text = GUIDE.read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    for k, block in enumerate(blocks):
        path = tmp_path / f"readme-{k}.toml"
        path.write_text(block, encoding="utf-8")
        assert load_config(path).geometry.a > 0


def test_readme_tour_runs(tmp_path, monkeypatch):
    """Each line of the README's short tour but the report exits 0 in a fresh folder, in
    order; the config
    `kitune show` writes is read back by every later command (the rig reaches 120 deg only:
    the joint range it was given by the preset is fitted again, not refused)."""
    import contextlib
    import io
    import shlex
    from kitune.reports.cli import main
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    tour = text.split("## A short tour", 1)[1]
    block = re.search(r"```sh\n(.*?)```", tour, flags=re.S).group(1)
    monkeypatch.chdir(tmp_path)
    lines = [line.split("#", 1)[0].strip() for line in block.splitlines()]
    assert len(lines) >= 6
    for line in filter(None, lines):
        argv = shlex.split(line)
        assert argv[0] == "kitune", line
        target = None
        if ">" in argv:
            target, argv = argv[argv.index(">") + 1], argv[:argv.index(">")]
        if argv[1] == "report":  # a report from a config: tests/reports/test_pdf.py
            continue
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv[1:])
        assert code == 0, (line, err.getvalue())
        if target:
            (tmp_path / target).write_text(out.getvalue())
