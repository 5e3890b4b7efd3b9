"""The layout is what docs/architecture.md says: every module named there exists and every module is named, the
import graph runs one way (the import contracts in pyproject.toml, and no cycles), only the modules the page
names do I/O, and MAVLink numbers come from one module."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "uavgso"
ARCHITECTURE = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")

#: Module import cycles that exist and why (none may be added): trajectory.plan_trajectory hands the smooth mode
#: to smooth.py, which builds on trajectory.py's Trajectory (a lazy import; to go with the trajectory rework);
#: geometry.World builds a site's prisms with sites/prisms.py, which builds on geometry's Cylinder and EPS (a
#: lazy import, so that maps without sites never load shapely; to go when the solids get a module of their own).
KNOWN_CYCLES = {frozenset({"uavgso.trajectory", "uavgso.smooth"}), frozenset({"uavgso.geometry", "uavgso.sites.prisms"})}

#: The modules that may do I/O (docs/architecture.md, "Where I/O happens"), as path prefixes under uavgso/.
IO_MODULES = ("files.py", "bench.py", "bench_plots.py", "plot.py", "link/", "sim/", "offboard/mavsdk_backend.py",
              "cli/", "sites/plot.py", "sites/testing.py")
_IO_CALLS = {"open", "print", "input"}
_IO_METHODS = {"read_text", "write_text", "read_bytes", "write_bytes", "savefig", "mavlink_connection", "sendto",
               "recvfrom", "mkdir", "unlink"}
_IO_IMPORTS = {"socket", "selectors", "serial", "subprocess", "mavsdk", "shutil", "tempfile"}


def _modules() -> dict[str, Path]:
    """Module name -> file, for every module of the package."""
    out = {}
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _runtime_nodes(tree: ast.AST):
    """Every node, except those under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            continue
        yield node
        yield from _runtime_nodes(node)


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules ``name`` imports at run time (anywhere in it, functions included; not those
    imported for annotations only: the simulated vehicle's parts name the vehicle they belong to)."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")[: len(name.split(".")) - node.level + is_package]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                candidate = f"{target}.{alias.name}"
                found.add(candidate if candidate in known else target)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m in known and m != name}


def test_the_page_names_every_module_and_only_modules_that_exist():
    named = set(re.findall(r"(?<![\w/.])((?:[a-z_]+/)*[a-z_0-9]+\.py)\b", ARCHITECTURE))
    named = {n for n in named if not n.startswith(("tests/", "benchmarks/", "test_"))}
    files = {str(f.relative_to(PACKAGE)) for f in PACKAGE.rglob("*.py") if f.name != "__init__.py"}
    assert sorted(named - files) == [], "named in docs/architecture.md but not a module"
    assert sorted(files - named) == [], "modules docs/architecture.md does not name"
    packages = {str(d.relative_to(PACKAGE)) for d in PACKAGE.iterdir() if (d / "__init__.py").exists()}
    assert all(f"`{p}/`" in ARCHITECTURE or f"({p}/)" in ARCHITECTURE or f" {p}/" in ARCHITECTURE
               for p in packages), packages


def test_the_import_contracts_hold():
    # in a child process: import-linter's command configures logging, disabling every logger that exists
    code = ("import sys; from importlinter.cli import lint_imports; "
            f"sys.exit(lint_imports(config_filename={str(ROOT / 'pyproject.toml')!r}, no_cache=True, no_logo=True))")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_no_module_import_cycles():
    modules = _modules()
    graph = {name: _imports(name, path, set(modules)) for name, path in modules.items()}
    cycles = []
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(frozenset(component))

    for name in graph:
        if name not in index:
            visit(name)
    assert set(cycles) <= KNOWN_CYCLES, [sorted(c) for c in cycles if c not in KNOWN_CYCLES]
    assert graph["uavgso.trajectory"] >= {"uavgso.smooth"}  # the known cycle still exists (else drop it above)


def test_only_the_named_modules_do_io():
    offenders = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = str(path.relative_to(PACKAGE))
        if rel.startswith(IO_MODULES) or rel == "__main__.py":
            continue
        hits = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _IO_CALLS:
                hits.add(node.func.id)
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in _IO_METHODS:
                hits.add(node.func.attr)
            elif isinstance(node, ast.Import):
                hits.update(a.name for a in node.names if a.name.split(".")[0] in _IO_IMPORTS)
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in _IO_IMPORTS:
                hits.add(node.module or "")
            elif (isinstance(node, ast.Attribute) and node.attr in ("stdout", "stderr", "stdin")
                  and isinstance(node.value, ast.Name) and node.value.id == "sys"):
                hits.add(f"sys.{node.attr}")
        if hits:
            offenders[rel] = sorted(hits)
    assert offenders == {}


def test_mavlink_numbers_are_written_down_in_one_module_only():
    """No module but autopilot/mavlink.py assigns a MAVLink constant (MAV_*, MAVLINK_MSG_ID_*, MSG_*) a number."""
    pattern = re.compile(r"^_?(MAV_|MAVLINK_MSG_ID_|MSG_)")
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "autopilot" / "mavlink.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, int):
                found += [f"{path.relative_to(PACKAGE)}: {t.id}" for t in node.targets
                          if isinstance(t, ast.Name) and pattern.match(t.id)]
    assert found == []
