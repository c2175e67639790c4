"""The README's Python example runs as written (the README stays true)."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_python_example_runs():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    namespace = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own README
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


def test_readme_configs_load(tmp_path):
    """Every TOML block of the README is a config kitune reads."""
    from kitune.symbolic import load_config
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    for k, block in enumerate(blocks):
        path = tmp_path / f"readme-{k}.toml"
        path.write_text(block, encoding="utf-8")
        assert load_config(path).geometry.a > 0
