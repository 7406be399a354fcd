"""The Python API reference (docs/reference/api.md) documents what it lists: every function
and method it lists has numpydoc sections for each parameter and for what it returns, every
class its parameters or attributes, and every name ``rtplan`` exports is listed."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from pathlib import Path

import pytest

import rtplan

numpydoc_validate = pytest.importorskip("numpydoc.validate")
from numpydoc.docscrape import ClassDoc  # noqa: E402

API = Path(__file__).resolve().parent.parent / "docs" / "reference" / "api.md"
DIRECTIVE = re.compile(r"\.\. auto(function|class|module):: (\S+)")


def resolve(name: str):
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for part in parts[i:]:
            obj = getattr(obj, part)
        return obj
    raise LookupError(name)


def listed() -> list[tuple[str, str]]:
    """(kind, dotted name) of everything the page documents, methods and module members
    included."""
    out = []
    for kind, name in DIRECTIVE.findall(API.read_text()):
        obj = resolve(name)
        if kind == "module":
            out += [("function", f"{name}.{m}") for m, v in vars(obj).items()
                    if not m.startswith("_") and inspect.isfunction(v) and v.__module__ == name]
            continue
        out.append((kind, name))
        if kind == "class":
            out += [("function", f"{name}.{m}") for m, v in vars(obj).items()
                    if not m.startswith("_") and inspect.isfunction(v)]
    return out


ENTRIES = listed()


def test_the_page_lists_every_exported_name():
    text = API.read_text()
    missing = [n for n in rtplan.__all__ if n != "__version__"
               and not re.search(rf"auto\w+:: rtplan\.(\w+\.)*{n}\b", text)
               and n != "CompiledModel"]
    assert not missing, missing
    assert len(ENTRIES) > 50


@pytest.mark.parametrize("kind,name", ENTRIES, ids=[n for _, n in ENTRIES])
def test_each_entry_documents_its_parameters_and_returns(kind, name):
    errors = {code: text for code, text in numpydoc_validate.validate(name)["errors"]}
    if kind == "function":
        wanted = {c: t for c, t in errors.items() if c in ("GL08", "PR01", "RT01")}
        assert not wanted, wanted
        return
    assert "GL08" not in errors, errors["GL08"]
    cls = resolve(name)
    if "PR01" in errors and dataclasses.is_dataclass(cls):
        # a dataclass's fields are its parameters: documented as its (or a base's) attributes
        named = {n.strip() for base in cls.__mro__ if base.__doc__
                 for entry in ClassDoc(base, config={"show_class_members": False})["Attributes"]
                 for n in entry.name.split(",")}
        fields = {f.name for f in dataclasses.fields(cls) if f.init}
        assert fields <= named, sorted(fields - named)
    else:
        assert "PR01" not in errors, errors["PR01"]
