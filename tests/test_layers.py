"""The layers of the package, read from the source (every import, at module level or inside a
function): a module imports only from its own package or from lower layers, so nothing below
``sim/`` imports ``sim/`` (the config's schema included) and the parts of the rig (plant,
models, control) need nothing of one another."""

from __future__ import annotations

import ast
from pathlib import Path

import milrig

SRC = Path(milrig.__file__).parent

# lowest first; a module may import its own package and any package of a lower rank
RANK = {
    "errors": 0, "_inputs": 0, "_jit": 0, "_children": 0, "_process": 0,
    "schema": 1,
    "plant": 2, "models": 2, "control": 2,       # the rig's parts: each on its own
    "config": 3,                                 # the schema of every part, loading
    "sim": 4,                                    # the loop, runs, the run engine
    "io": 5,                                     # formats, the single run's figures and views
    "sweeps": 6,                                 # the wings (one capability each) ...
    "identification": 7, "reproduction": 7,
    "comparison": 8,                             # ... over the wings it builds on
    "export": 9, "api": 9,
    "cli": 10,
    "": 11,                                      # milrig/__init__.py, __main__.py
}


def _package(module: str) -> str:
    parts = module.split(".")
    return "" if len(parts) < 2 or parts[1] in ("__init__", "__main__") else parts[1]


def _imports(path: Path) -> list[str]:
    rel = path.relative_to(SRC.parent).with_suffix("")
    here = list(rel.parts[:-1])   # the package the module is in (for __init__: itself)
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
                out += [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            elif node.module and node.module.split(".")[0] == "milrig":
                out.append(node.module)
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.split(".")[0] == "milrig"]
    return out


def _edges() -> list[tuple[str, str, str]]:
    edges = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        source = _package(".".join(rel.parts))
        for target in _imports(path):
            edges.append((source, _package(target), str(path.relative_to(SRC))))
    return edges


def test_every_package_has_a_layer():
    packages = {p.name if p.is_dir() else p.stem for p in SRC.iterdir()
                if (p.is_dir() and (p / "__init__.py").exists()) or p.suffix == ".py"}
    packages.discard("__init__")
    packages.discard("__main__")
    assert packages <= set(RANK), packages - set(RANK)


def test_imports_go_down_the_layers_only():
    edges = _edges()
    assert len(edges) > 200   # the walk reads the imports (relative, absolute, in functions)
    up = [(f, s, t) for s, t, f in edges
          if t != s and (RANK[t] > RANK[s] or (RANK[t] == RANK[s] and 2 <= RANK[s] < RANK[""]))]
    assert not up, up


def test_the_reading_sees_a_known_import():
    # config.py imports the compensators' registry (relative, ``from .control import ...``)
    assert ("config", "control", "config.py") in _edges()


def test_no_package_is_named_like_an_api_function():
    # milrig.run, milrig.identify, ... are the API's functions, loaded on first use; importing a
    # subpackage of the same name would put the module on the package in the function's place
    names = {p.name if p.is_dir() else p.stem for p in SRC.iterdir()}
    assert not names & set(milrig._API), names & set(milrig._API)
