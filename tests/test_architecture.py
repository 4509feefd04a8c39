"""The project's import graph has no cycle (an import at any nesting level counts), nor has
the graph of its concept packages, whose floors are those README.md states."""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: folder -> dotted package name, as pyproject's package-dir installs them
PACKAGES = {ROOT / "adrc_mj": "adrc_mj", ROOT / "models": "adrc_mj.models",
            ROOT / "envs": "adrc_mj.envs"}
#: Top-level modules that belong to the ``cli`` floor.
CLI_MODULES = ("cli", "export_cli")


def module_files(packages):
    """``{dotted module name: path}`` of every .py file of the packages."""
    modules = {}
    for folder, dotted in packages.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join([dotted, *parts])] = path
    return modules


def imported_names(module, path, is_package):
    """Dotted names that ``module`` imports, at any nesting level (``from a import b`` gives
    ``a.b`` and ``a``: the caller keeps the longest one that is a module)."""
    base = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield [alias.name]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                target = ".".join(anchor + ([node.module] if node.module else []))
            else:
                target = node.module
            yield [f"{target}.{alias.name}" for alias in node.names] + [target]


def import_graph(packages):
    """``{module: set of project modules it imports}``; importing ``a.b.c`` is an edge to
    ``a.b.c`` only (the implicit import of the parent packages' ``__init__`` is no edge)."""
    modules = module_files(packages)
    graph = {}
    for name, path in modules.items():
        edges = set()
        for candidates in imported_names(name, path, path.name == "__init__.py"):
            for candidate in candidates:
                if candidate in modules:
                    edges.add(candidate)
                    break
        graph[name] = edges - {name}
    return graph


def find_cycle(graph):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def concept_package(module, root="adrc_mj"):
    """The concept package of a module: ``adrc_mj.kernel.design`` -> ``kernel``, the top-level
    ``cli`` modules -> ``cli``, the package ``adrc_mj`` itself (its public names) -> ``adrc_mj``."""
    parts = module.split(".")
    if parts == [root]:
        return root
    return "cli" if parts[1] in CLI_MODULES else parts[1]


def package_graph(graph, root="adrc_mj"):
    """``{package: {package it imports: [(module, imported module), ...]}}`` from the module
    graph, without the imports inside a package."""
    packages = {}
    for module, imported in graph.items():
        a = concept_package(module, root)
        edges = packages.setdefault(a, {})
        for other in sorted(imported):
            b = concept_package(other, root)
            if b != a:
                edges.setdefault(b, []).append((module, other))
    return packages


def floors_upward(packages, floors):
    """The imports that do not go to a lower floor: ``(package, package, its module imports)``."""
    return [(a, b, why) for a, edges in sorted(packages.items()) for b, why in sorted(edges.items())
            if floors.index(b) >= floors.index(a)]


def readme_floors():
    """The floor order of README.md's Layout section, bottom to top."""
    found = re.search(r"^Floors, bottom to top: (.*?)\.$", (ROOT / "README.md").read_text(),
                      re.M | re.S)
    assert found, "README.md states no floors"
    return re.findall(r"`(\w+)`", found.group(1))


def test_the_checker_finds_a_nested_relative_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from pkg import a\n")
    (pkg / "a.py").write_text("import math\n\ndef f():\n    from .sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from ..a import f\n")
    graph = import_graph({pkg: "pkg"})
    assert graph["pkg.a"] == {"pkg.sub.b"} and graph["pkg.sub.b"] == {"pkg.a"}
    assert graph["pkg.sub"] == set()  # no implicit edge to a parent __init__
    assert set(find_cycle(graph)) == {"pkg.a", "pkg.sub.b"}
    (pkg / "sub" / "b.py").write_text("import pkg.sub\n")
    assert find_cycle(import_graph({pkg: "pkg"})) is None


def test_the_project_has_no_import_cycle():
    graph = import_graph(PACKAGES)
    assert len(graph) > 20  # the walk saw the project
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_package_checker_finds_a_cycle_and_an_import_up(tmp_path):
    pkg = tmp_path / "pkg"
    for sub in ("low", "high"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "high" / "b.py").write_text("from pkg.low import a\n")
    (pkg / "low" / "a.py").write_text("def f():\n    from ..high import b\n")  # lazy, relative
    (pkg / "low" / "c.py").write_text("from pkg.low import a\n")  # inside a package: no edge
    packages = package_graph(import_graph({pkg: "pkg"}), root="pkg")
    assert packages["low"] == {"high": [("pkg.low.a", "pkg.high.b")]}
    assert set(find_cycle({a: set(e) for a, e in packages.items()})) == {"low", "high"}
    assert floors_upward(packages, ["low", "high", "pkg"]) == [
        ("low", "high", [("pkg.low.a", "pkg.high.b")])]
    (pkg / "low" / "a.py").write_text("def f():\n    pass\n")
    packages = package_graph(import_graph({pkg: "pkg"}), root="pkg")
    assert find_cycle({a: set(e) for a, e in packages.items()}) is None
    assert floors_upward(packages, ["low", "high", "pkg"]) == []
    assert floors_upward(packages, ["high", "low", "pkg"]) == [
        ("high", "low", [("pkg.high.b", "pkg.low.a")])]


def test_the_concept_packages_keep_the_floors_of_the_readme():
    """Every package imports only packages of lower floors (so there is no package cycle);
    the package ``adrc_mj`` itself, which re-exports the public names, is above them all."""
    floors = readme_floors()
    packages = package_graph(import_graph(PACKAGES))
    assert set(packages) == {*floors, "models", "adrc_mj"}, "a package without a floor"
    assert find_cycle({a: set(e) for a, e in packages.items()}) is None
    up = floors_upward(packages, ["models", *floors, "adrc_mj"])
    assert up == [], "imports that go up a floor: " + "; ".join(
        f"{a} -> {b} ({', '.join(f'{m} imports {o}' for m, o in why)})" for a, b, why in up)


@pytest.mark.parametrize("path", sorted(module_files(PACKAGES).values()), ids=str)
def test_no_module_over_600_lines(path):
    assert len(path.read_text().splitlines()) <= 600


def test_the_command_line_and_the_package_import_no_heavy_library():
    """``adrc-mj --help`` and ``import adrc_mj`` stay quick: python-control, scipy.signal,
    mujoco, rerun, matplotlib, pandas and dask are imported only where used."""
    import subprocess
    import sys

    heavy = ("control", "scipy.signal", "mujoco", "rerun", "matplotlib", "pandas", "dask")
    code = ("import sys, adrc_mj, adrc_mj.cli; "
            f"print([m for m in {heavy!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]", out.stdout


def readme_package_tables():
    """``{package: modules named in its table}`` of README.md's Layout section."""
    text = (ROOT / "README.md").read_text()
    start = text.index("The library is grouped into packages by concept.")
    section = text[start:text.index("\n## ", start)]
    parts = re.split(r"\n`adrc_mj\.(\w+)`[^\n]*\n", section)
    return {package: {name for row in re.findall(r"^\| (.*?) \|", body, re.M)
                      for name in re.findall(r"`(\w+)`", row)}
            for package, body in zip(parts[1::2], parts[2::2])}


def test_the_readme_has_a_table_for_each_package_naming_each_of_its_modules():
    tables = readme_package_tables()
    assert set(tables) == set(readme_floors()) - {"cli"}
    for package, named in tables.items():
        folder = ROOT / "envs" if package == "envs" else ROOT / "adrc_mj" / package
        modules = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"} | {
            p.name for p in folder.iterdir() if (p / "__init__.py").is_file()}
        assert named == modules, package


def test_the_package_docstring_names_the_floors_of_the_readme():
    doc = ast.get_docstring(ast.parse((ROOT / "adrc_mj" / "__init__.py").read_text()))
    found = re.search(r"bottom to top: (.*?)\n\(", doc, re.S)
    assert found and re.findall(r"``(\w+)``", found.group(1)) == readme_floors()
