"""The package's import graph, and the rules its layers keep.

    python -m wgpu_illum.testing.imports            # layer -> layers it imports, then each module's imports
    python -m wgpu_illum.testing.imports --layers   # only the layer graph

Every ``import`` and ``from ... import`` in every module counts, at module level or inside a
function (a lazy import is still a dependency).  The layers, bottom to top::

    core                      errors, struct layouts, enums, camera math, shared definitions
    scene  mesh  images       the scene model; meshes; image files       (each imports core only)
    reference                 the float64 twin                          (core only: never the GPU side)
    plan                      a Scene turned into records and meshes    (core, scene, mesh, images)
    gpu                       context, shaders, pipelines, passes, readback   (+ plan)
    conform  bench  radiosity tools on top of the renderer and the twin (radiosity: the light-map baker)
    batch                     sweeps and executors: many frames on the renderer   (+ gpu)
    app                       the package root, __main__ and the command line (everything but testing)
    testing                   the fuzzer and this module (may import test-only dependencies)

``check()`` returns the violations: an import a layer may not make, a cycle between modules, and
the runtime (every layer but testing) importing a test-only dependency (a package that only the
``test`` extra of pyproject.toml installs).
"""

from __future__ import annotations

import argparse
import ast
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
NAME = PACKAGE.name

_BELOW = {
    "core": set(),
    "scene": {"core"},
    "mesh": {"core"},
    "images": {"core"},
    "reference": {"core"},
    "plan": {"core", "scene", "mesh", "images"},
    "gpu": {"core", "scene", "mesh", "images", "plan"},
}
_BELOW["conform"] = set(_BELOW) | {"gpu"}
_BELOW["radiosity"] = set(_BELOW["conform"])
_BELOW["bench"] = _BELOW["conform"] | {"conform"}
_BELOW["batch"] = set(_BELOW["conform"])
_BELOW["app"] = _BELOW["bench"] | {"bench", "batch", "radiosity"}
_BELOW["testing"] = _BELOW["app"] | {"app"}
#: each layer and the layers it may import (besides itself)
ALLOWED: dict[str, frozenset] = {k: frozenset(v) for k, v in _BELOW.items()}
LAYERS = tuple(ALLOWED)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in ALLOWED and (PACKAGE / parts[1]).is_dir():
        return parts[1]
    return "app"


def _imports_of(path: Path, module: str) -> list[tuple[str, int]]:
    """(imported module, line) for every import in the file; relative imports resolved."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_pkg else module.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            out.append((src, node.lineno))
            # "from pkg import submodule" depends on the submodule
            for a in node.names:
                cand = f"{src}.{a.name}"
                if cand.startswith(NAME + ".") and _exists(cand):
                    out.append((cand, node.lineno))
    return out


def _exists(module: str) -> bool:
    rel = Path(*module.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def graph() -> dict[str, dict[str, int]]:
    """module -> {imported module: first line}; package modules and top-level third-party names."""
    g: dict[str, dict[str, int]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        mod = module_name(path)
        deps: dict[str, int] = {}
        for dep, line in _imports_of(path, mod):
            if dep.startswith(NAME + ".") or dep == NAME:
                while dep != NAME and not _exists(dep):      # "from a.b import name": a.b is the module
                    dep = dep.rsplit(".", 1)[0]
            else:
                dep = dep.split(".")[0]
            if dep and dep != mod:
                deps.setdefault(dep, line)
        g[mod] = deps
    return g


def test_only_dependencies(pyproject: Path | None = None) -> set[str]:
    """Import names of the packages only the ``test`` extra installs."""
    data = tomllib.loads((pyproject or PACKAGE.parent / "pyproject.toml").read_text())
    proj = data["project"]

    def names(reqs):
        out = set()
        for r in reqs:
            n = r.split(";")[0]
            for c in "<>=!~[ ":
                n = n.split(c)[0]
            out.add(n.strip().lower().replace("-", "_"))
        return out
    extras = proj.get("optional-dependencies", {})
    others = names(proj.get("dependencies", []))
    for k, v in extras.items():
        if k != "test":
            others |= names(v)
    only = names(extras.get("test", [])) - others
    # distribution name -> import name where they differ
    return {{"flip_evaluator": "flip_evaluator"}.get(n, n) for n in only}


def _cycles(g: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, {}):
            if w not in g or w == NAME:       # the root package re-exports; importing it is not a layer edge
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def check(g: dict[str, dict[str, int]] | None = None) -> list[str]:
    """Every violation of the layer rules, one line each (empty: the house is in order)."""
    g = g if g is not None else graph()
    bad = []
    test_only = test_only_dependencies()
    for mod, deps in sorted(g.items()):
        layer = layer_of(mod)
        path = f"{mod.replace('.', '/')}.py"
        for dep, line in sorted(deps.items()):
            if dep.startswith(NAME + "."):
                dl = layer_of(dep)
                if dl != layer and dl not in ALLOWED[layer]:
                    bad.append(f"{path}:{line}: {layer} imports {dep} ({dl}): {layer} may import only "
                               f"{', '.join(sorted(ALLOWED[layer])) or 'nothing else'}")
            elif dep == NAME and layer != "app" and layer != "testing":
                bad.append(f"{path}:{line}: {layer} imports the package root (import the module itself)")
            elif dep in test_only and layer != "testing":
                bad.append(f"{path}:{line}: the runtime imports {dep}, a test-only dependency")
    for comp in _cycles(g):
        bad.append("import cycle: " + " -> ".join(comp + comp[:1]))
    return bad


def layer_graph(g: dict[str, dict[str, int]] | None = None) -> dict[str, set[str]]:
    g = g if g is not None else graph()
    out: dict[str, set[str]] = defaultdict(set)
    for mod, deps in g.items():
        out[layer_of(mod)]
        for dep in deps:
            if dep.startswith(NAME + ".") and layer_of(dep) != layer_of(mod):
                out[layer_of(mod)].add(layer_of(dep))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wgpu_illum.testing.imports", description=__doc__.splitlines()[0])
    ap.add_argument("--layers", action="store_true", help="print only the layer graph")
    args = ap.parse_args(argv)
    g = graph()
    lg = layer_graph(g)
    print("layer -> layers it imports")
    for layer in LAYERS:
        print(f"  {layer:10s} -> {', '.join(l for l in LAYERS if l in lg.get(layer, ())) or '-'}")
    if not args.layers:
        print("\nmodule -> package modules it imports")
        for mod in sorted(g):
            deps = sorted(d for d in g[mod] if d.startswith(NAME + "."))
            print(f"  {mod} -> {', '.join(d[len(NAME) + 1:] for d in deps) or '-'}")
    bad = check(g)
    for b in bad:
        print(b)
    print(f"{len(g)} modules, {sum(len(v) for v in g.values())} imports, {len(bad)} violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
