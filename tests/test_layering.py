"""Imports flow one way, symbolic <- tuning <- reports; heavy libraries only where allowed."""

import ast
import importlib.metadata
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("symbolic", "tuning", "reports")
BANNED = {
    "symbolic": {"tuning", "reports", "control", "matplotlib", "scipy"},
    "tuning": {"reports", "matplotlib"},
}


def _imports(path):
    """(line, absolute module name) of every import, relative ones resolved in kitune."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = ["kitune", *path.relative_to(ROOT).parent.parts]  # symbolic/x.py is kitune.symbolic.x
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                yield node.lineno, ".".join(base + ([node.module] if node.module else []))
            else:
                yield node.lineno, node.module


def _top(name):
    """The layer or library an absolute module name belongs to."""
    parts = name.split(".")
    return parts[1] if parts[0] == "kitune" and len(parts) > 1 else parts[0]


@pytest.mark.parametrize("package", sorted(BANNED))
def test_no_backward_imports(package):
    bad = [f"{path.relative_to(ROOT)}:{line}: {name}"
           for path in sorted((ROOT / package).rglob("*.py"))
           for line, name in _imports(path) if _top(name) in BANNED[package]]
    assert not bad, "backward or heavy imports:\n" + "\n".join(bad)


def test_imports_are_relative_or_kitune_qualified():
    """No module of the package imports a bare ``symbolic``, ``tuning`` or ``reports``."""
    bad = [f"{path.relative_to(ROOT)}:{line}: {name}"
           for package in PACKAGES + ("kitune",) for path in sorted((ROOT / package).rglob("*.py"))
           for line, name in _imports(path) if name.split(".")[0] in PACKAGES]
    assert not bad, "\n".join(bad)


def test_python_control_only_through_the_adaptor():
    users = sorted(str(path.relative_to(ROOT)) for package in ("tuning", "reports")
                   for path in (ROOT / package).rglob("*.py")
                   if any(_top(name) == "control" for _, name in _imports(path)))
    assert set(users) <= {"tuning/_lti.py"}, users


def test_installed_distribution_adds_only_the_kitune_name(tmp_path):
    """The installed distribution provides one top-level import name; the folders are not."""
    names = sorted(top for top, dists in importlib.metadata.packages_distributions().items()
                   if "kitune" in dists)
    assert names == ["kitune"], names
    entry = [e for e in importlib.metadata.entry_points(group="console_scripts")
             if e.name == "kitune"]
    assert [e.value for e in entry] == ["kitune.reports.cli:main"]
    code = ("import importlib.util, kitune.symbolic, kitune.tuning, kitune.reports; "
            "print([n for n in ('symbolic', 'tuning', 'reports') "
            "if importlib.util.find_spec(n) is not None])")
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60, check=True)
    assert res.stdout.strip() == "[]", res.stdout + res.stderr
