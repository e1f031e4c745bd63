"""Clean layers: no import cycles inside `pipeline/`, `pipeline.config`
importable without torch or highway-env, stages that never import each other, benchmarks that
import `pipeline` and not `stages`."""

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, top_level_only: bool = True) -> set[str]:
    """Modules `path` imports at module level (imports inside functions are lazy by design)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                raise StopIteration(path[path.index(n):] + [n])
            if n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    try:
        for m in sorted(graph):
            if m not in state:
                visit(m)
    except StopIteration as cycle:
        return cycle.value
    return None


def pipeline_modules() -> dict[str, Path]:
    return {module_name(p): p for p in (REPO / "pipeline").rglob("*.py")}


def layer(module: str) -> str:
    """pipeline.sim.env -> pipeline.sim; pipeline.config -> pipeline.config."""
    parts = module.split(".")
    return ".".join(parts[:2])


def test_no_import_cycles_between_modules_or_between_subpackages_of_pipeline():
    modules = pipeline_modules()
    imports = {m: {i for i in imports_of(p) if i in modules and i != m} for m, p in modules.items()}
    cycle = find_cycle(imports)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
    layers: dict[str, set[str]] = {}
    for m, targets in imports.items():
        if m == "pipeline":  # the package root registers the env: not a layer
            continue
        layers.setdefault(layer(m), set()).update(layer(t) for t in targets if layer(t) not in (layer(m), "pipeline"))
    cycle = find_cycle(layers)
    assert cycle is None, "cycle between layers: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_pipeline_config_imports_neither_torch_nor_highway_env():
    code = "import sys, pipeline.config, pipeline.summary; print(sorted(m for m in ('torch', 'highway_env') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


def test_stages_never_import_stages_and_benchmarks_never_import_stages():
    for path in list((REPO / "stages").glob("*.py")) + list((REPO / "benchmarks").glob("*.py")):
        stages = {i for i in imports_of(path, top_level_only=False) if i == "stages" or i.startswith("stages.")}
        assert not stages, f"{path.relative_to(REPO)} imports {sorted(stages)}"


def test_no_function_in_the_package_is_longer_than_60_lines():
    long = []
    for path in (REPO / "pipeline").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 60:
                long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long


def test_benchmarks_import_no_other_benchmark_and_edit_no_import_path():
    for path in sorted((REPO / "benchmarks").glob("*.py")):
        text = path.read_text()
        others = {i for i in imports_of(path, top_level_only=False) if i.startswith("benchmarks.")}
        assert not others, f"{path.relative_to(REPO)} imports {sorted(others)}"
        assert "sys.path" not in text, f"{path.relative_to(REPO)} edits sys.path"
        assert "noqa: E402" not in text, f"{path.relative_to(REPO)} imports after code"
