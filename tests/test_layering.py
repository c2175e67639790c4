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
    assert set(users) <= {"tuning/analysis/lti.py"}, users


def test_installed_distribution_adds_only_the_kitune_name(tmp_path):
    """The installed distribution provides one top-level import name; the folders are not."""
    names = sorted(top for top, dists in importlib.metadata.packages_distributions().items()
                   if "kitune" in dists)
    assert names == ["kitune"], names
    entry = [e for e in importlib.metadata.entry_points(group="console_scripts")
             if e.name == "kitune"]
    assert [e.value for e in entry] == ["kitune.reports.cli:entry"]
    code = ("import importlib.util, kitune.symbolic, kitune.tuning, kitune.reports; "
            "print([n for n in ('symbolic', 'tuning', 'reports') "
            "if importlib.util.find_spec(n) is not None])")
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60, check=True)
    assert res.stdout.strip() == "[]", res.stdout + res.stderr


#: Packages whose modules count as one node of the import graph: a sub-package's private
#: modules are its implementation, the package is what others import.
_UNITS = ("symbolic/params", "reports/commands", "reports/explore",
          *(f"tuning/{p.name}" for p in sorted((ROOT / "tuning").iterdir())
            if (p / "__init__.py").is_file()))


def _module(path):
    """The dotted name of a source file (``symbolic/x.py`` is ``kitune.symbolic.x``)."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[0] != "kitune":
        parts = ("kitune", *parts)
    return ".".join(parts).removesuffix(".__init__")


def _files():
    return sorted(p for package in PACKAGES + ("kitune",) for p in (ROOT / package).rglob("*.py")
                  if p.name != "__main__.py")


def _unit(name):
    """The graph node of a module name: its package where it belongs to one of ``_UNITS``."""
    for unit in _UNITS:
        dotted = "kitune." + unit.replace("/", ".")
        if name == dotted or name.startswith(dotted + "."):
            return dotted
    return name


def _targets(path):
    """(line, module, names) of every kitune import of a file, function-level ones included;
    ``from pkg import sub`` of a submodule names the submodule."""
    modules = {_module(p) for p in _files()}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            here = _module(path).split(".")
            if path.name != "__init__.py":
                here = here[:-1]
            base = (here[:len(here) - (node.level - 1)] if node.level else [])
            mod = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                sub = f"{mod}.{alias.name}"
                yield node.lineno, (sub if sub in modules else mod), alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, None


def test_no_private_names_across_packages():
    """Nothing outside a package imports its private modules (``_name.py``) or names."""
    bad = []
    for path in _files():
        here = _unit(_module(path))
        for line, mod, name in _targets(path):
            if not mod.startswith("kitune") or _unit(mod) == here:
                continue
            private_module = any(part.startswith("_") and part != "__init__"
                                 for part in mod.split(".")[1:])
            if private_module or (name or "").startswith("_") and name != "__version__":
                bad.append(f"{path.relative_to(ROOT)}:{line}: {mod} {name}")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    """The import graph (function-level imports included, each sub-package one node) has no
    cycle: every module can be understood from the ones below it."""
    graph = {}
    for path in _files():
        here = _unit(_module(path))
        graph.setdefault(here, set()).update(
            _unit(mod) for _, mod, _ in _targets(path)
            if mod.startswith("kitune.") and _unit(mod) != here)
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
