"""The package's layers (docs/architecture.md): every import goes down, none goes round.

Every ``import`` in the package is read from the source (module level and inside
functions alike), and each must go from a layer to one below it (or to its own
package, or to a domain package earlier in the domain order). The test fails naming
the file, the line and the import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "camproj"

# each layer in the order its members may import each other (earlier ones only)
ORDER = (
    ("_core", "errors", "frames", "geometry", "scenes"),
    ("rig",),
    ("reference",),
    ("sim", "recorded"),  # implementations of rig/, beside each other
    ("calib", "perception", "feedback", "servo", "coersu", "g2f"),  # the systems' domain
    ("eval",),
    ("app",),
    ("trials",),
    ("cli", "__main__"),
)
LAYERS = {name: i for i, names in enumerate(ORDER) for name in names}
DOMAIN = ORDER[4]
# layers that must not import a lower one all the same: the domain and the evaluators
# see a rig only through rig/'s protocols, never its simulated implementation
NOT_BELOW = {
    "sim": ("calib", "perception", "feedback", "servo", "coersu", "g2f", "eval"),
    "recorded": ("calib", "perception", "feedback", "servo", "coersu", "g2f", "eval"),
}
FORBIDDEN_OUTSIDE = {"pybullet": ("sim",), "pybullet_data": ("sim",)}


def _part(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "camproj":
        return None
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            # "from camproj import _core" names a module of the package
            if mod == "camproj":
                out.extend((node.lineno, f"camproj.{a.name}") for a in node.names)
    return out


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


FILES = sorted(PACKAGE.rglob("*.py"))


def test_every_file_is_in_a_layer():
    unknown = {f.relative_to(PACKAGE).parts[0].removesuffix(".py") for f in FILES}
    unknown -= set(LAYERS) | {"__init__"}
    assert not unknown, f"packages in no layer (add them to docs/architecture.md): {unknown}"


def _violations(path: Path, me: str, imports: list[tuple[int, str]]) -> list[str]:
    bad = []
    for line, mod in imports:
        top = mod.split(".")[0]
        if top in FORBIDDEN_OUTSIDE and me not in FORBIDDEN_OUTSIDE[top]:
            bad.append(f"{path.name}:{line} imports {mod} (only {FORBIDDEN_OUTSIDE[top]} may)")
        part = _part(mod)
        if part is None or part == "" or part == me or part not in LAYERS:
            continue
        mine, theirs = LAYERS[me], LAYERS[part]
        if me in NOT_BELOW.get(part, ()):
            bad.append(f"{path.name}:{line} imports {mod}: {me} sees rigs through rig/ only")
        elif mine == theirs:
            group = ORDER[mine]
            if group.index(part) > group.index(me):
                bad.append(f"{path.name}:{line} imports {mod}: later in its layer ({me} -> {part})")
        elif theirs > mine:
            bad.append(f"{path.name}:{line} imports {mod}: upward ({me} -> {part})")
    return bad


def _domain_violations(path: Path, imports: list[tuple[int, str]]) -> list[str]:
    bad = []
    for line, mod in imports:
        hit = mod.split(".")[0] in ("pybullet", "pybullet_data") or any(
            mod == f"camproj.{p}" or mod.startswith(f"camproj.{p}.")
            for p in ("sim", "eval", "app", "trials", "cli")
        )
        if hit:
            bad.append(f"{path.name}:{line} imports {mod}")
    return bad


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_down(path):
    me = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
    if me == "__init__":
        return
    bad = _violations(path, me, _imports(path))
    assert not bad, "\n".join(bad)


def test_domain_packages_see_neither_the_simulator_nor_its_truth():
    """The issue's check, stated on its own: no domain package imports camproj.sim,
    pybullet, the evaluators or the application layer."""
    bad = []
    for path in FILES:
        if path.relative_to(PACKAGE).parts[0] in DOMAIN:
            bad += _domain_violations(path, _imports(path))
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    names = {_module_name(p) for p in FILES}
    graph: dict[str, set[str]] = {}
    for path in FILES:
        me = _module_name(path)
        deps = set()
        for _, mod in _imports(path):
            while mod and mod not in names:
                mod = mod.rpartition(".")[0]
            if mod and mod != me and mod != "camproj" and not me.startswith(mod + "."):
                deps.add(mod)
        graph[me] = deps
    cycle = _find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state and (cyc := visit(d)):
                return cyc
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (cyc := visit(n)):
            return cyc
    return None


def test_the_checker_can_fail():
    """A domain module importing the simulator, a cycle and a later domain package are
    all caught (the checker is not vacuous)."""
    probe = PACKAGE / "servo" / "probe.py"
    imports = [(1, "camproj.sim.rig"), (2, "pybullet"), (3, "camproj.coersu.ga"),
               (4, "camproj.app.grasp")]  # fmt: skip
    bad = _violations(probe, "servo", imports)
    assert len(bad) == 4, bad
    assert any("rig/ only" in b for b in bad) and any("pybullet" in b for b in bad)
    assert any("later in its layer" in b for b in bad) and any("upward" in b for b in bad)
    assert _domain_violations(probe, imports)
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None
