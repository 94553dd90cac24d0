"""The layout shows the architecture: dependencies point one way, no package reaches into
another's private modules, and no two modules import each other (directly or round a loop).
In tests/, no test file imports another: shared fixtures live in tests/fixtures.py (and
tests/conftest.py), shared helpers in tests/helpers.py and its neighbours.

Read from the source with ``ast``: every import, the lazy ones inside functions and those
for type checking too (a loop of type annotations is still a loop in the design)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = (
    "benches",
    "flightlog",
    "groundstation",
    "hopper",
    "onboard",
    "robot_link",
    "sim2d",
    "sim3d",
    "web_assets",
)
ALLOWED = {
    "onboard": set(),
    "robot_link": {"onboard"},
    "sim2d": {"robot_link", "onboard"},
    "sim3d": {"sim2d", "onboard"},
    "flightlog": {"robot_link"},
    "groundstation": {"onboard", "robot_link", "web_assets", "flightlog"},
    "web_assets": set(),
    "benches": {
        "onboard",
        "robot_link",
        "sim2d",
        "sim3d",
        "groundstation",
        "web_assets",
        "flightlog",
    },
    "hopper": {"onboard", "robot_link", "sim2d", "sim3d", "groundstation", "benches", "flightlog"},
}
"""Which of our packages each may import: onboard (the robot's algorithms, pure) at the
bottom, robot_link (the contract, the transport and the robot side's core) above it,
groundstation -> robot_link <- sim2d <- sim3d (the 3D robot reuses the planar one's
numbers, sensors and leg model), the flight log beside the link (the station records),
the command line and the benches on top."""


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Modules of ours that module NAME imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            for alias in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in MODULES else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return {m for m in found if m.split(".")[0] in PACKAGES and m in MODULES}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_dependencies_point_one_way():
    wrong = [
        f"{a} imports {b}"
        for a, targets in GRAPH.items()
        for b in targets
        if b.split(".")[0] != a.split(".")[0] and b.split(".")[0] not in ALLOWED[a.split(".")[0]]
    ]
    assert not wrong


def test_no_module_imports_another_package_s_private_module():
    wrong = []
    for a, targets in GRAPH.items():
        a_package = a if MODULES[a].name == "__init__.py" else a.rpartition(".")[0]
        for b in targets:
            parent, _, leaf = b.rpartition(".")
            # b's parent package must be a's own package or one that contains it
            if leaf.startswith("_") and not (a_package + ".").startswith(parent + "."):
                wrong.append(f"{a} imports {b}")
    assert not wrong


def test_no_import_circle():
    """No module reaches itself through its imports (a package's __init__ importing its
    own submodules is the one loop Python needs, and those submodules must not import
    the package back)."""
    circles = []
    for start in GRAPH:
        stack = [(start, [start])]
        seen = set()
        while stack:
            node, trail = stack.pop()
            for nxt in GRAPH[node]:
                if nxt == start:
                    circles.append(" -> ".join([*trail, nxt]))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*trail, nxt]))
    assert not circles, circles[:5]


def test_the_command_line_package_is_only_the_command_line():
    """Robot-side processes live with their packages; nothing imports the command line."""
    importers = [a for a, targets in GRAPH.items() for b in targets if b.startswith("hopper")]
    assert all(a.startswith("hopper") for a in importers)
    for name in MODULES:
        if name.startswith("hopper."):
            text = MODULES[name].read_text()
            assert "import serial" not in text and "import pymunk" not in text, name
    assert (ROOT / "web_assets" / "gamepad.js").is_file()
    assert not (ROOT / "groundstation" / "web_assets").exists()


def test_the_repository_stands_alone():
    """No file points to material a user who cloned only this repository does not have."""
    private = "../" + "shared"  # split so that this file does not match itself
    offenders = [
        str(p.relative_to(ROOT))
        for p in ROOT.rglob("*")
        if p.is_file()
        and p.suffix in {".py", ".md", ".js", ".toml", ".txt"}
        and not any(part.startswith(".") for part in p.relative_to(ROOT).parts)
        and "egg-info" not in str(p)
        and private in p.read_text(errors="replace")
    ]
    assert not offenders


def _test_modules_imported_by(path: Path) -> set[str]:
    """The ``tests.test_*`` modules that the file at PATH imports, anywhere in it (absolute,
    ``from tests import test_x``, or relative to the tests package)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level == 1:  # tests/ is one package deep: `.x` is tests.x
                base = ".".join(["tests", *([node.module] if node.module else [])])
            found.add(base)
            if base == "tests":  # `from tests import test_x` imports the module
                found.update(f"tests.{alias.name}" for alias in node.names)
    return {m for m in found if m.startswith("tests.test_")}


def test_no_test_module_imports_another():
    """Fixtures and helpers two test files share live in tests/fixtures.py, tests/helpers.py
    (or tests/conftest.py), not in one of the test files; and those import no test file."""
    wrong = [
        f"{path.name} imports {module}"
        for path in sorted((ROOT / "tests").glob("*.py"))
        for module in sorted(_test_modules_imported_by(path))
    ]
    assert not wrong


def test_the_tests_start_playwright_in_one_place():
    """Playwright's sync API cannot run twice at once in one thread: a test file that started
    its own beside tests/fixtures.py's (one per test module, shared by its browser tests) fails
    after any browser test of that module. The tests launch Chromium through
    tests/fixtures.py (``browser``, ``launch_chromium``); the benches, each its own process or
    test module, start their own."""
    wrong = [
        path.name
        for path in sorted((ROOT / "tests").glob("*.py"))
        if path.name not in ("fixtures.py", "test_layout.py")
        and "sync_playwright" in path.read_text(encoding="utf-8")
    ]
    assert not wrong


def test_each_enum_is_defined_once():
    """One definition of each enum (the gait Phase was a string on board and an IntEnum on the
    wire): no two classes of ours derived from an ``enum`` base share a name."""
    seen: dict[str, list[str]] = {}
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and any(
                "Enum" in ast.unparse(b) or "Flag" in ast.unparse(b) for b in node.bases
            ):
                seen.setdefault(node.name, []).append(name)
    assert "Phase" in seen
    assert {k: v for k, v in seen.items() if len(v) > 1} == {}
