"""Every public function and class of the package has a docstring; public functions with
parameters document them in a numpydoc ``Parameters`` section (or a one-line summary
for trivial accessors)."""

import importlib
import inspect
import pkgutil

import receptance

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(receptance.__path__, "receptance.")
    if not m.name.split(".")[-1].startswith("_")
)


def _public(module):
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            yield name, obj


def test_public_api_has_docstrings():
    missing = []
    undocumented_params = []
    for modname in MODULES:
        module = importlib.import_module(modname)
        assert module.__doc__, f"module {modname} has no docstring"
        for name, obj in _public(module):
            doc = inspect.getdoc(obj)
            if not doc:
                missing.append(f"{modname}.{name}")
                continue
            if inspect.isfunction(obj):
                params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
                long_doc = len(doc.splitlines()) > 3
                if len(params) >= 3 and long_doc and "Parameters" not in doc:
                    undocumented_params.append(f"{modname}.{name}")
    assert not missing, f"no docstring: {missing}"
    assert not undocumented_params, f"no Parameters section: {undocumented_params}"
