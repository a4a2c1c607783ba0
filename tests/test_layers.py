"""The floors of docs/architecture.md ("Dependencies"), checked over every import of every
module, those inside functions included (a deferred import is a dependency all the same).

swarm_bus is the floor; world_service and monitor stand on it; robot_agent stands on it
(its learning code also on world_service, to train on exactly the world's physics); deploy
on all of them; nothing of ours imports deploy. And no two modules import each other, even
through others: a circle means neither can be understood, tested or moved alone. What one
package uses of another is public (no underscore), and nothing below deploy finds files inside it."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.helpers import REPO

PACKAGES = ("swarm_bus", "world_service", "monitor", "robot_agent", "deploy")
# package -> the packages of ours it may import
FLOORS = {
    "swarm_bus": set(),
    "world_service": {"swarm_bus"},
    "monitor": {"swarm_bus"},
    "robot_agent": {"swarm_bus"},
    "deploy": {"swarm_bus", "world_service", "monitor", "robot_agent"},
}
# (module prefix, package): the documented exceptions (docs/architecture.md)
EXCEPTIONS = {("robot_agent.learning", "world_service")}
# Circles that exist today, to be taken apart; a new one fails (none is left)
KNOWN_CIRCLES: set[frozenset] = set()


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every module name `path` imports, relative imports resolved, at any depth of its code."""
    mod = module_name(path)
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package[: len(package) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return out


def our_modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}


def test_every_package_stands_on_its_floors_only():
    wrong = []
    for mod, path in sorted(our_modules().items()):
        pkg = mod.split(".")[0]
        for imported in sorted(imports_of(path)):
            other = imported.split(".")[0]
            if other in PACKAGES and other != pkg and other not in FLOORS[pkg] \
                    and not any(mod.startswith(prefix) and other == p for prefix, p in EXCEPTIONS):
                wrong.append(f"{mod} imports {imported}")
    assert not wrong, "imports against docs/architecture.md's floors:\n" + "\n".join(wrong)


def is_private(dotted: str) -> bool:
    """A dotted name with a part that starts with an underscore (a dunder is no such part)."""
    return any(p.startswith("_") and not (p.startswith("__") and p.endswith("__")) for p in dotted.split("."))


def private_reaches(mod: str, path: Path) -> list[str]:
    """What `mod` takes from another package's private modules or names: every import at any
    depth, and every attribute read through a name an import bound (``swarm_bus._guards.X``
    after ``import swarm_bus``, ``_cli._parser`` after ``from robot_agent.learning import cli as _cli``)."""
    own = mod.split(".")[0]
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]

    def foreign(dotted: str) -> bool:
        return dotted.split(".")[0] in PACKAGES and dotted.split(".")[0] != own

    tree = ast.parse(path.read_text(), str(path))
    bound: dict[str, str] = {}  # local name -> the dotted name of ours it stands for
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if foreign(a.name) and is_private(a.name):
                    found.append(f"{mod}:{node.lineno} imports {a.name}")
                local = a.asname or a.name.split(".")[0]
                bound[local] = a.name if a.asname else local
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package[: len(package) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            for a in node.names:
                full = f"{base}.{a.name}"
                if foreign(base) and is_private(full):
                    found.append(f"{mod}:{node.lineno} imports {full}")
                bound[a.asname or a.name] = full
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            chain, root = [node.attr], node.value
            while isinstance(root, ast.Attribute):
                chain.append(root.attr)
                root = root.value
            if isinstance(root, ast.Name) and foreign(bound.get(root.id, "")):
                found.append(f"{mod}:{node.lineno} reads {'.'.join([bound[root.id], *reversed(chain)])}")
    return found


def test_no_package_reaches_into_another_packages_private_parts():
    """What one package uses of another is public (no underscore): exported by the owner's
    curated __init__ or a public module, so the owner may change all the rest."""
    found = [line for mod, path in sorted(our_modules().items()) for line in private_reaches(mod, path)]
    assert not found, f"{len(found)} uses of another package's private modules or names:\n" + "\n".join(found)


def strings_naming_deploy(path: Path) -> list[str]:
    """The string constants of `path`, docstrings aside, that name deploy or a path inside it."""
    tree = ast.parse(path.read_text(), str(path))
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                  and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return [f"{path.relative_to(REPO)}:{n.lineno} {n.value!r}" for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docstrings
            and (n.value == "deploy" or n.value.startswith(("deploy/", "deploy.", "deploy:")))]


def test_nothing_below_deploy_finds_files_inside_it():
    """No import is not enough: a path built to deploy/scenarios is a dependency on deploy too.
    Shipped scenarios are found through an entry point (importlib.resources), not a path."""
    found = [line for mod, path in sorted(our_modules().items()) if not mod.startswith("deploy")
             for line in strings_naming_deploy(path)]
    assert not found, "modules below deploy that name it:\n" + "\n".join(found)


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                elif nxt in on:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    m = stack.pop()
                    on.discard(m)
                    comp.append(m)
                    if m == node:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def module_graph() -> dict[str, set[str]]:
    mods = our_modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        for imported in imports_of(path):
            # a package's __init__ re-exports its modules: depending on it is not a circle of theirs
            if imported in mods and imported != mod and not mod.startswith(imported + "."):
                graph[mod].add(imported)
    return graph


def test_no_circle_between_modules():
    graph = module_graph()
    found = [c for c in circles(graph) if frozenset(c) not in KNOWN_CIRCLES]
    assert not found, "modules that import each other (through others too):\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_checks_can_fail():
    """The contract's own ablation: a circle and a floor broken on purpose are found."""
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []
    assert "deploy" not in FLOORS["robot_agent"] and "robot_agent" not in FLOORS["monitor"]
    assert is_private("swarm_bus._disk.write_atomic") and is_private("swarm_bus._enc_hook")
    assert not is_private("swarm_bus.disk.write_atomic") and not is_private("deploy.__main__")
