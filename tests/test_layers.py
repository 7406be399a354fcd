"""The layers of the package, held as the code's own imports say: the engine (rtplan.mdp)
imports nothing else of rtplan, the command line is imported by nothing but ``python -m
rtplan``, no package imports one above it, and no two import each other."""

import ast
from collections import defaultdict

from helpers import ROOT

# lowest first; a package may import its own layer's and those below
LAYERS = [
    {"mdp"},                                        # the engine
    {"machine", "output"},                          # this machine; what commands write
    {"model"},                                      # a PwD model as data
    {"pwd"},                                        # its semantics
    {"strategies"},                                 # the strategies a user can name
    {"checking", "data", "ql", "sensitivity", "gym", "perception"},
    {"paper", "explain"},                           # readable rules use the checkers
    {"sweep"},
    {"explore"},                                    # the web page reads a study's parameters
    {"__init__"},                                   # rtplan itself: its version, its names
    {"cli", "__main__"},
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def imports() -> dict[str, set[str]]:
    """Per top-level part of rtplan (a subpackage, or a module beside them), the others it
    imports, anywhere in its files."""
    found: dict[str, set[str]] = defaultdict(set)
    package = ROOT / "rtplan"
    for path in package.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        part = parts[1] if len(parts) > 1 else "__init__"
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = parts if path.name == "__init__.py" else parts[:-1]
                    base = base[:len(base) - node.level + 1]
                    module = [*base, *(node.module.split(".") if node.module else [])]
                    # "from . import x": x may be a module of that package
                    targets += [[*module, alias.name] for alias in node.names]
                else:
                    module = (node.module or "").split(".")
                targets.append(module)
            elif isinstance(node, ast.Import):
                targets += [alias.name.split(".") for alias in node.names]
            for target in targets:
                if target[0] == "rtplan":
                    other = target[1] if len(target) > 1 else "__init__"
                    if other in RANK and other != part:
                        found[part].add(other)
    return found


def test_every_part_has_a_layer():
    package = ROOT / "rtplan"
    parts = {p.stem for p in package.glob("*.py")} | {
        p.name for p in package.iterdir() if (p / "__init__.py").exists()}
    assert parts == set(RANK), parts ^ set(RANK)


def test_the_engine_stands_alone():
    assert imports()["mdp"] == set()


def test_no_layer_imports_one_above_it():
    above = [(part, other) for part, others in imports().items() for other in others
             if RANK[other] > RANK[part]]
    assert not above, above


def test_the_command_line_is_imported_by_nothing():
    assert [part for part, others in imports().items() if "cli" in others] == ["__main__"]


def test_no_two_parts_import_each_other():
    found = imports()
    seen: set[str] = set()

    def walk(part: str, path: tuple[str, ...]) -> None:
        for other in found.get(part, ()):
            assert other not in path, path + (other,)
            walk(other, path + (other,))

    for part in list(found):
        walk(part, (part,))
        seen.add(part)


def test_the_check_reads_imports_as_they_are(tmp_path):
    """The checks are not vacuous: the engine's packages import each other, and the parts
    above import the engine."""
    found = imports()
    assert {"mdp", "model", "pwd"} <= found["cli"] and "mdp" in found["pwd"]


def test_every_name_the_analyses_import_from_rtplan_exists():
    """The analyses and benchmarks are not run by the suite (they time peers and take
    minutes); a module moved or a name renamed must still not break them unseen."""
    import importlib
    import importlib.util

    def exists(module, name: str) -> bool:
        if hasattr(module, name):
            return True
        try:                                    # a submodule not imported yet
            return importlib.util.find_spec(f"{module.__name__}.{name}") is not None
        except ModuleNotFoundError:
            return False

    missing = []
    for path in sorted((ROOT / "analyses").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and not node.level and node.module \
                    and node.module.split(".")[0] == "rtplan":
                module = importlib.import_module(node.module)
                missing += [f"{path.name}: {node.module}.{a.name}" for a in node.names
                            if not exists(module, a.name)]
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == "rtplan":
                        importlib.import_module(a.name)
    assert not missing
