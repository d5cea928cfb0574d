"""The import graph flows one way: the learner and the tasks never import the command line
(only their `if __name__ == "__main__"` entry blocks do), and no module imports itself back."""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("ppo_mjx", "envs")


def _modules() -> dict[str, str]:
    """{dotted module name: path} of every module in PACKAGES."""
    out = {}
    for pkg in PACKAGES:
        for name in os.listdir(os.path.join(ROOT, pkg)):
            if name.endswith(".py"):
                mod = pkg if name == "__init__.py" else f"{pkg}.{name[:-3]}"
                out[mod] = os.path.join(ROOT, pkg, name)
    return out


def _is_main_block(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.If)
        and isinstance(node.test, ast.Compare)
        and isinstance(node.test.left, ast.Name)
        and node.test.left.id == "__name__"
    )


def _imports(path: str, modules: set[str]) -> set[str]:
    """Modules of PACKAGES that `path` imports anywhere (module level or inside functions),
    except inside its `if __name__ == "__main__":` block."""
    found = set()

    def visit(node):
        if _is_main_block(node):
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in modules)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.update(f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in modules)
            if node.module in modules:
                found.add(node.module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(open(path).read()))
    return found


def test_only_entry_blocks_import_the_command_line():
    modules = _modules()
    offenders = {m for m, p in modules.items() if m != "ppo_mjx.cli" and "ppo_mjx.cli" in _imports(p, set(modules))}
    assert not offenders, f"import ppo_mjx.cli only under `if __name__ == '__main__':` ({sorted(offenders)})"


def test_the_import_graph_has_no_cycle():
    modules = _modules()
    graph = {m: _imports(p, set(modules)) - {m} for m, p in modules.items()}
    graph = {m: {d for d in deps if not (m.startswith(d + ".") or d == m.split(".")[0])} for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(m, path):
        if state.get(m) == 1:
            raise AssertionError("import cycle: " + " -> ".join(path + [m]))
        if state.get(m) == 2:
            return
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            visit(d, path + [m])
        state[m] = 2

    for m in sorted(graph):
        visit(m, [])
