"""Imports flow one way, symbolic <- tuning <- reports; heavy libraries only where allowed."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
BANNED = {
    "symbolic": {"tuning", "reports", "control", "matplotlib", "scipy"},
    "tuning": {"reports", "matplotlib"},
}


def _imports(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module


@pytest.mark.parametrize("package", sorted(BANNED))
def test_no_backward_imports(package):
    bad = [f"{path.relative_to(ROOT)}:{line}: {name}"
           for path in sorted((ROOT / package).rglob("*.py"))
           for line, name in _imports(path) if name.split(".")[0] in BANNED[package]]
    assert not bad, "backward or heavy imports:\n" + "\n".join(bad)


def test_python_control_only_through_the_adaptor():
    users = sorted(str(path.relative_to(ROOT)) for package in ("tuning", "reports")
                   for path in (ROOT / package).rglob("*.py")
                   if any(name.split(".")[0] == "control" for _, name in _imports(path)))
    assert set(users) <= {"tuning/_lti.py"}, users
