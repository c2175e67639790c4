"""Public functions document every parameter (numpydoc), and float parameters state a unit."""

import importlib
import inspect
import pathlib
import re
import warnings

import pytest
from numpydoc.docscrape import FunctionDoc

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODULES = ["kitune"] + sorted(
    ".".join(("kitune",) + path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
    for package in ("symbolic", "tuning", "reports")
    for path in (ROOT / package).rglob("*.py")
    if path.name != "__main__.py"
)
UNIT = re.compile(r"\[[^\]]+\]")


def _public_callables(module):
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            for meth_name, meth in vars(obj).items():
                if inspect.isfunction(meth) and not meth_name.startswith("_"):
                    yield f"{name}.{meth_name}", meth


@pytest.mark.parametrize("module_name", MODULES)
def test_module_has_docstring_and_all(module_name):
    module = importlib.import_module(module_name)
    assert module.__doc__ and module.__doc__.strip(), module_name
    assert hasattr(module, "__all__"), module_name


@pytest.mark.parametrize("module_name", MODULES)
def test_parameters_documented_with_units(module_name):
    module = importlib.import_module(module_name)
    problems = []
    for name, fn in _public_callables(module):
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL,)]
        if not params:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            doc = FunctionDoc(fn)
        documented = {}
        for entry in doc["Parameters"]:
            for pname in entry.name.split(","):
                documented[pname.strip().lstrip("*")] = entry
        for p in params:
            key = p.name
            if key not in documented:
                problems.append(f"{name}: parameter {key!r} is not documented")
                continue
            entry = documented[key]
            if re.search(r"\bfloat\b|array_like", entry.type) and not UNIT.search(
                    " ".join(entry.desc)):
                problems.append(f"{name}: float parameter {key!r} states no unit [..]")
    assert not problems, "\n".join(problems)
