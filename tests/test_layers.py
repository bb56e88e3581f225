"""The house's rules, read from the sources (AST, nothing imported): every module imports
only its own layer and those below it, there are no import circles, and no function-level
imports inside the package (except optional or heavy dependencies, listed here)."""
import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "pkmjax"

# the layer of each subpackage: a module may import modules of its own layer and of lower
# ones.  optim needs only backend (its rank sits below model so that nothing else can leak in).
LAYERS = {
    "backend": 0, "math": 0,
    "optim": 1,
    "model": 2, "kinematics": 3, "dynamics": 4, "collision": 4, "sections": 5, "task": 6,
    "synthesis": 7, "io": 8, "structures": 8, "paper": 9, "viz": 10,
}
# packages that optim may not import although their rank is lower than its own is not an
# issue: optim's rank 1 lets it see backend and math only
# function-level imports allowed inside the package: (module, imported module)
LAZY_ALLOWED = {
    ("pkmjax.backend.compile", "importlib.metadata"),  # package metadata on request
    ("pkmjax.backend.compile", "jax._src"),  # private API, read only when asked
    ("pkmjax.optim.generation", "evosax.algorithms"),  # evosax's algorithms when one is built
    ("pkmjax.viz.robot", "mpl_toolkits.mplot3d.art3d"),  # matplotlib's 3D toolkit
    ("pkmjax.io.mujoco_check", "mujoco"),  # an optional dependency (the mujoco extra)
    ("pkmjax.io.simulate", "mujoco"),
    ("pkmjax.viz.mujoco_model", "mujoco"),
    ("pkmjax.viz.mujoco_model", "PIL"),  # Pillow (matplotlib's dependency) writes the GIF
}


def modules():
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name, path):
    """(top-level pkmjax imports, function-level imports of anything) of a module"""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    top, lazy = [], []

    def target(node):
        if isinstance(node, ast.Import):
            return [a.name for a in node.names]
        base = node.module or ""
        if node.level:
            pkg = name.split(".") if is_pkg else name.split(".")[:-1]
            pkg = pkg[:len(pkg) - node.level + 1]
            base = ".".join(pkg + ([base] if base else []))
        # "from pkg import module" imports the module
        mods = modules()
        return [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]

    def visit(node, depth):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                (lazy if depth else top).extend(target(child))
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef,
                                    ast.Lambda)):
                visit(child, depth + 1)
            elif isinstance(child, ast.If) and getattr(child.test, "id", "") == "TYPE_CHECKING":
                continue
            else:
                visit(child, depth)

    visit(tree, 0)
    return [t for t in top if t == "pkmjax" or t.startswith("pkmjax.")], lazy


def _layer(mod):
    parts = mod.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def graph():
    return {m: _imports(m, p) for m, p in modules().items()}


def test_every_subpackage_has_a_layer():
    subs = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert subs == set(LAYERS)
    # nothing but the top level's __init__ sits outside a subpackage
    assert [p.name for p in PKG.glob("*.py")] == ["__init__.py"]


def test_imports_follow_the_layer_order():
    bad = []
    for mod, (top, _) in graph().items():
        if mod == "pkmjax":
            continue  # the top level gathers the workflow names
        mine = _layer(mod)
        for t in top:
            theirs = _layer(t)
            if t == "pkmjax":
                bad.append(f"{mod} imports the top level pkmjax")
            elif theirs is not None and theirs > mine:
                bad.append(f"{mod} (layer {mine}) imports {t} (layer {theirs})")
            elif mod.split(".")[1] == "optim" and t.split(".")[1] not in ("backend", "optim"):
                bad.append(f"{mod}: optim needs only backend, imports {t}")
    assert not bad, "\n".join(bad)


def test_no_import_circles():
    g = {m: {t for t in top if t in modules()} for m, (top, _) in graph().items()}
    # a package's __init__ importing its own modules is no circle
    for m in g:
        g[m] = {t for t in g[m] if not t.startswith(m + ".")}
    state, stack, cycles = {}, [], []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(g[m]):
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                dfs(t)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            dfs(m)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_no_function_level_imports_in_the_package():
    bad = []
    for mod, (_, lazy) in graph().items():
        for t in lazy:
            if not any(mod == m and (t == a or t.startswith(a + ".")) for m, a in LAZY_ALLOWED):
                bad.append(f"{mod}: {t}")
    assert not bad, "function-level imports:\n" + "\n".join(bad)


def test_the_layer_test_catches_what_it_should(tmp_path, monkeypatch):
    """The checks above on a small tree with an upward import, a circle and a lazy import."""
    pkg = tmp_path / "pkmjax"
    for sub in LAYERS:
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "model" / "a.py").write_text("from pkmjax.synthesis import b\n")
    (pkg / "synthesis" / "b.py").write_text("from pkmjax.model import a\n")
    (pkg / "math" / "c.py").write_text("def f():\n    import pkmjax.model.a\n")
    monkeypatch.setattr(__import__(__name__), "PKG", pkg)
    import pytest
    with pytest.raises(AssertionError, match="model.a .layer 2. imports pkmjax.synthesis.b"):
        test_imports_follow_the_layer_order()
    with pytest.raises(AssertionError, match="pkmjax.model.a -> pkmjax.synthesis.b"):
        test_no_import_circles()
    with pytest.raises(AssertionError, match="pkmjax.math.c: pkmjax.model.a"):
        test_no_function_level_imports_in_the_package()
