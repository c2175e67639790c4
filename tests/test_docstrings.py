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


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_run(module_name):
    """The Examples sections run as written (what ``--doctest-modules`` would do, but on the
    installed ``kitune.*`` modules rather than a second copy imported from the folders)."""
    import doctest
    module = importlib.import_module(module_name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, module_name) if t.examples]
    for test in tests:
        runner.run(test)
    assert runner.failures == 0, f"{runner.failures} docstring example(s) failed in {module_name}"


def _result_classes():
    import dataclasses

    from kitune.symbolic.results import Result
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if (inspect.isclass(obj) and dataclasses.is_dataclass(obj)
                    and obj.__module__ == module.__name__):
                yield obj, issubclass(obj, Result)


def test_every_result_dataclass_serialises_itself():
    """Every public dataclass of the package is a Result (has to_dict), except parameter
    sections, which serialise through ActuatorParams.to_dict and TOML."""
    from kitune.symbolic import params
    sections = {getattr(params, n) for n in ("Geometry", "Muscle", "Dynamics", "Payload",
                                             "TuningDefaults", "Pressure", "Controller",
                                             "ActuatorParams")}
    missing = [cls.__qualname__ for cls, ok in _result_classes() if not ok and cls not in sections]
    assert not missing, missing
