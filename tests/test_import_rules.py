"""The layering the code keeps (docs/architecture.md, "Boundaries"), checked on the source itself.

- `shared/interpretrt/` never imports a service's code; a service
  (`services/<name>/interpretrt/<name>/`) never imports another service's code. Services and
  shared code meet only through definitions in shared/ (the store's API in `store_api`, the drive
  owner claim in `drive_owner`, ...).
- The composition roots, named in `COMPOSITION_ROOTS` with the reason each has, run every part in
  one process on purpose and may import any of them; nothing else imports a composition root.
- `shared/interpretrt/policy/` has no import cycle: none at module level, and none at all once the
  function-level imports named in `LAZY_POLICY_EDGES` (each with its reason) are set aside.

Every `.py` file is parsed with `ast`; imports at any depth count (module level, inside functions,
under `if`/`try`), `import x` and `from x import y` alike, and so do `importlib.import_module` and
`__import__` calls with a literal name, so an import cannot dodge the rule by being dynamic.
"""

from __future__ import annotations

import ast
import functools
import textwrap
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SERVICES = ("gateway", "restructurer", "simulator", "store", "trainer")
# Packages of shared/interpretrt/ that wire the parts together and so may import any service.
COMPOSITION_ROOTS = {
    "cli": "the `interpret` command runs each part in this process on purpose (`interpret "
           "gateway` serves the gateway's app, `interpret restructure` runs the restructurer's "
           "pipeline offline)",
    "bench": "the benches measure the parts themselves (the offline restructurer's pipeline) "
             "in one process, without the services around them",
}
# The only files that import a module whose name is computed (which no rule above can read), and
# why each may. A new one fails `test_dynamic_imports_are_the_known_ones` until it is named here.
DYNAMIC_IMPORTERS = {
    "shared/interpretrt/analysis/__init__.py": "the package's own modules, on first attribute use",
    "shared/interpretrt/carracing/__init__.py": "the package's own modules, on first attribute use",
    "shared/interpretrt/policy/__init__.py": "the package's own modules, on first attribute use",
    "services/restructurer/interpretrt/restructurer/__init__.py":
        "the package's own modules, on first attribute use",
    "shared/interpretrt/cli/main.py": "the command line's own topic modules",
    "shared/interpretrt/policy/runtime.py": "structure code's imports, limited to torch and math",
    "shared/interpretrt/policy/warmup.py": "the fork server's preload: shared modules and "
                                           "gymnasium, each optional",
    "shared/interpretrt/launcher/settings_catalog.py":
        "every part's settings class by name (services too, each only if installed), to render "
        "docs/configuration.md and to know every INTERPRET_ variable: it reads classes, it never "
        "runs a part",
}
# Function-level imports inside policy/ that a cycle check sets aside, with why they are lazy.
LAZY_POLICY_EDGES = {
    ("interpretrt.policy.sandbox", "interpretrt.policy.warmup"):
        "importing warmup runs a training step (its purpose): only a sandbox child may do that",
}


@dataclass(frozen=True)
class Import:
    path: Path
    line: int
    module: str
    top_level: bool


def _literal_import(node: ast.Call) -> str | None:
    """The module of `importlib.import_module("x")` / `__import__("x")`, if named literally."""
    func = node.func
    named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
        isinstance(func, ast.Name) and func.id in ("import_module", "__import__"))
    if named and node.args and isinstance(node.args[0], ast.Constant) \
            and isinstance(node.args[0].value, str):
        return node.args[0].value
    return None


def _computed_import(node: ast.AST) -> bool:
    if not isinstance(node, ast.Call):
        return False
    func = node.func
    named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
        isinstance(func, ast.Name) and func.id in ("import_module", "__import__"))
    return named and _literal_import(node) is None


def _package_of(path: Path, base: Path) -> list[str]:
    # a/b/c.py and a/b/__init__.py both sit in package a.b
    return list(path.relative_to(base).parts[:-1])


def _module_name(path: Path, base: Path) -> str:
    parts = list(path.relative_to(base).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(node: ast.AST, path: Path, base: Path) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        if node.level:
            package = _package_of(path, base)
            package = package[:len(package) - node.level + 1]
            module = ".".join([*package, *([node.module] if node.module else [])])
        else:
            module = node.module or ""
        # `from pkg import name` may name a submodule: keep both, the rules look at the first
        # two components and the cycle check keeps whichever is a module of the package.
        return [module, *(f"{module}.{alias.name}" for alias in node.names)]
    if isinstance(node, ast.Call) and (name := _literal_import(node)):
        return [name]
    return []


def _is_type_checking(node: ast.AST) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


@functools.cache
def _parse(path: Path, mtime_ns: int) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def parse(path: Path) -> ast.Module:
    """The file's syntax tree, parsed once per version of the file."""
    return _parse(path, path.stat().st_mtime_ns)


def imports_of(path: Path, base: Path) -> Iterator[Import]:
    """Every import in `path` (a file under `base`, whose children are `interpretrt`)."""
    tree = parse(path)

    def visit(node: ast.AST, top_level: bool) -> Iterator[Import]:
        for module in _targets(node, path, base):
            yield Import(path, node.lineno, module, top_level)
        inner = top_level and not isinstance(
            node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda | ast.ClassDef)
        if _is_type_checking(node):
            inner = False  # never runs, so no cycle; still a layering question
        for child in ast.iter_child_nodes(node):
            yield from visit(child, inner)

    yield from visit(tree, True)


def _part_of_module(module: str) -> str | None:
    """Which part a module belongs to: a service, a composition root, shared, or none of ours."""
    parts = module.split(".")
    if parts[0] != "interpretrt" or len(parts) < 2:
        return None
    if parts[1] in SERVICES:
        return parts[1]
    if parts[1] in COMPOSITION_ROOTS:
        return f"composition root {parts[1]}"
    return "shared"


def source_files(root: Path) -> Iterator[tuple[Path, Path]]:
    """(file, its import base) for every .py file of shared/ and services/ under `root`."""
    base = root / "shared"
    for path in sorted((base / "interpretrt").rglob("*.py")):
        yield path, base
    services = root / "services"
    for service in sorted(services.iterdir() if services.is_dir() else ()):
        base = service
        for path in sorted((base / "interpretrt").rglob("*.py")):
            yield path, base


def layout_problems(root: Path) -> list[str]:
    """The checks below assume each service folder holds its own package and shared/ none."""
    problems = []
    for service in sorted((root / "services").iterdir()):  # a repository has services/
        if not (service / "interpretrt").is_dir():
            continue
        held = sorted(p.name for p in (service / "interpretrt").iterdir()
                      if p.name != "__pycache__")
        if held != [service.name] or service.name not in SERVICES:
            problems.append(f"services/{service.name}/interpretrt/ holds {held}: a service "
                            f"folder holds only its own package, named in SERVICES")
    for name in SERVICES:
        if (root / "shared" / "interpretrt" / name).exists():
            problems.append(f"shared/interpretrt/{name} has a service's name")
    return problems


def violations(root: Path) -> list[str]:
    """One line per import that breaks the layering: `file:line: rule (the import)`."""
    found = []
    for path, base in source_files(root):
        source = _part_of_module(_module_name(path, base))
        if source is None or source.startswith("composition root"):
            continue
        seen: set[tuple[int, str]] = set()
        for imp in imports_of(path, base):
            target = _part_of_module(imp.module)
            if target is None or target == source or target == "shared" \
                    or (imp.line, target) in seen:
                continue
            seen.add((imp.line, target))  # `from x import y`: x is named, not also x.y
            where = f"{path.relative_to(root)}:{imp.line}"
            if target.startswith("composition root"):
                rule = f"{where}: only the command line and the benches use a {target}"
            elif source == "shared":
                rule = f"{where}: shared code imports the {target} service's code"
            else:
                rule = f"{where}: the {source} service imports the {target} service's code"
            found.append(f"{rule} ({imp.module}); move what both need to shared/")
    return sorted(set(found))


def dynamic_imports(root: Path) -> dict[str, list[int]]:
    """File (relative to `root`) -> the lines that import a module by a computed name."""
    found: dict[str, list[int]] = {}
    for path, _ in source_files(root):
        tree = parse(path)
        lines = [node.lineno for node in ast.walk(tree) if _computed_import(node)]
        if lines:
            found[str(path.relative_to(root))] = sorted(lines)
    return found


def policy_graph(root: Path, top_level_only: bool) -> dict[str, set[str]]:
    """Module -> the policy modules it imports, within shared/interpretrt/policy."""
    base = root / "shared"
    package = base / "interpretrt" / "policy"
    modules = {_module_name(path, base): path for path in package.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for imp in imports_of(path, base):
            if top_level_only and not imp.top_level:
                continue
            if (name, imp.module) in LAZY_POLICY_EDGES and not top_level_only:
                continue
            # A parent package is imported before its modules anyway: no edge of its own.
            if imp.module in modules and imp.module != name and not name.startswith(
                    imp.module + "."):
                graph[name].add(imp.module)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


# --- the rules on this repository ------------------------------------------------------------


def test_the_layout_is_what_the_rules_assume() -> None:
    assert layout_problems(ROOT) == []


def test_no_part_imports_another_service() -> None:
    found = violations(ROOT)
    assert not found, "imports that break the layering:\n" + "\n".join(found)


def test_dynamic_imports_are_the_known_ones() -> None:
    assert set(dynamic_imports(ROOT)) == set(DYNAMIC_IMPORTERS), (
        "a module imported by a computed name escapes the rules; import it by name, or add the "
        "file to DYNAMIC_IMPORTERS with the reason")


def test_every_composition_root_exists() -> None:
    for name in COMPOSITION_ROOTS:
        assert (ROOT / "shared" / "interpretrt" / name / "__init__.py").is_file(), name


def test_the_policy_package_has_no_module_level_import_cycle() -> None:
    cycle = find_cycle(policy_graph(ROOT, top_level_only=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_policy_package_has_no_cycle_held_by_function_level_imports() -> None:
    cycle = find_cycle(policy_graph(ROOT, top_level_only=False))
    assert cycle is None, "import cycle (counting imports inside functions): " + " -> ".join(
        cycle or [])


def test_the_lazy_policy_edges_still_exist() -> None:
    graph = policy_graph(ROOT, top_level_only=False)
    base = ROOT / "shared"
    for source, target in LAZY_POLICY_EDGES:
        path = base / Path(*source.split(".")).with_suffix(".py")
        lazy = [imp for imp in imports_of(path, base) if imp.module == target]
        assert lazy and not any(imp.top_level for imp in lazy), (source, target)
        assert target not in graph[source]


# --- the checker catches what it is meant to catch --------------------------------------------


def _tree(tmp: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return tmp


def test_the_checker_names_each_broken_rule_with_file_and_line(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "shared/interpretrt/jobs/__init__.py": "",
        "shared/interpretrt/jobs/a.py": """\
            import json
            from interpretrt.store_api import schemas
            from interpretrt.store.models import JobRow
            """,
        "shared/interpretrt/jobs/b.py": """\
            def later():
                import interpretrt.gateway.settings
            """,
        "shared/interpretrt/jobs/c.py": """\
            import importlib
            from interpretrt import trainer
            mod = importlib.import_module("interpretrt.restructurer.pipeline")
            """,
        "shared/interpretrt/jobs/d.py": "from interpretrt.cli import main\n",
        "shared/interpretrt/cli/__init__.py": "",
        "shared/interpretrt/cli/main.py": "from interpretrt.gateway import app\n",
        "services/gateway/interpretrt/gateway/__init__.py": "",
        "services/gateway/interpretrt/gateway/routes.py": """\
            from interpretrt.gateway import app
            from interpretrt.simulator.owners import owner_claim
            """,
        "services/store/interpretrt/store/__init__.py": "",
        "services/store/interpretrt/store/app.py": "from . import models\nfrom ..store import x\n",
    })
    found = violations(root)
    assert found == sorted([
        "services/gateway/interpretrt/gateway/routes.py:2: the gateway service imports the "
        "simulator service's code (interpretrt.simulator.owners); move what both need to shared/",
        "shared/interpretrt/jobs/a.py:3: shared code imports the store service's code "
        "(interpretrt.store.models); move what both need to shared/",
        "shared/interpretrt/jobs/b.py:2: shared code imports the gateway service's code "
        "(interpretrt.gateway.settings); move what both need to shared/",
        "shared/interpretrt/jobs/c.py:2: shared code imports the trainer service's code "
        "(interpretrt.trainer); move what both need to shared/",
        "shared/interpretrt/jobs/c.py:3: shared code imports the restructurer service's code "
        "(interpretrt.restructurer.pipeline); move what both need to shared/",
        "shared/interpretrt/jobs/d.py:1: only the command line and the benches use a "
        "composition root cli (interpretrt.cli); move what both need to shared/",
    ])


def test_the_checker_finds_an_import_by_computed_name(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "shared/interpretrt/jobs/e.py": """\
            import importlib
            part = "gateway"
            importlib.import_module("interpretrt." + part)
            __import__(f"interpretrt.{part}.app")
            importlib.import_module("json")
            """,
    })
    assert dynamic_imports(root) == {"shared/interpretrt/jobs/e.py": [3, 4]}


def test_the_checker_passes_a_clean_tree(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "shared/interpretrt/store_api/__init__.py": "from interpretrt.input_rules import x\n",
        "services/trainer/interpretrt/trainer/tasks.py": """\
            from interpretrt.store_api import schemas
            from interpretrt.trainer import drive
            """,
    })
    assert violations(root) == []


def test_the_layout_check_refuses_a_second_package_in_a_service(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "services/gateway/interpretrt/gateway/__init__.py": "",
        "services/gateway/interpretrt/store/__init__.py": "",
        "shared/interpretrt/trainer/__init__.py": "",
    })
    assert layout_problems(root) == [
        "services/gateway/interpretrt/ holds ['gateway', 'store']: a service folder holds only "
        "its own package, named in SERVICES",
        "shared/interpretrt/trainer has a service's name",
    ]


def test_the_cycle_check_finds_a_cycle_held_by_a_function_level_import(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "shared/interpretrt/policy/__init__.py": "from interpretrt.policy.errors import E\n",
        "shared/interpretrt/policy/errors.py": "E = 1\n",
        "shared/interpretrt/policy/artifact.py": """\
            from interpretrt.policy.errors import E

            def rebuild():
                from interpretrt.policy.runtime import load
            """,
        "shared/interpretrt/policy/runtime.py": """\
            from typing import TYPE_CHECKING
            from interpretrt.policy import artifact
            if TYPE_CHECKING:
                from interpretrt.policy.training import T
            """,
        "shared/interpretrt/policy/training.py": "from interpretrt.policy import runtime\n",
    })
    assert find_cycle(policy_graph(root, top_level_only=True)) is None
    assert find_cycle(policy_graph(root, top_level_only=False)) == [
        "interpretrt.policy.artifact", "interpretrt.policy.runtime", "interpretrt.policy.artifact"]
    assert policy_graph(root, top_level_only=True)["interpretrt.policy.training"] == {
        "interpretrt.policy.runtime"}
