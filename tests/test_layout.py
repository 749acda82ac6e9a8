"""The package's structure: the spine (``shared/``, package ``tandem``) imports no service, no two
classes share a name, and every error Tandem raises on purpose derives from ``TandemError``."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import tandem
import tandem.har as har
from support.router import ROOT
from tandem.cli import SERVICE_COMMANDS, build_parser
from tandem.errors import TandemError

SERVICE_PACKAGES = ("har", "planner", "controller", "sim", "human", "console")
ENTRY_POINT = ROOT / "shared" / "cli.py"
"""The one module of the spine that may import services (lazily, per command)."""


def imported_modules(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in a module of ``package``, at any depth
    (inside functions too); ``from a import b`` counts as ``a`` and as ``a.b``."""
    parts = package.split(".")
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = parts[: len(parts) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            found.append((node.lineno, module))
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return found


def is_service(module: str) -> bool:
    parts = module.split(".")
    return len(parts) > 1 and parts[0] == "tandem" and parts[1] in SERVICE_PACKAGES


def service_imports(path: Path, package: str) -> list[str]:
    return [
        f"{line}: {module}"
        for line, module in imported_modules(path, package)
        if is_service(module)
    ]


def test_the_spine_imports_no_service() -> None:
    shared = ROOT / "shared"
    modules = sorted(shared.rglob("*.py"))
    assert shared / "launcher.py" in modules and shared / "bench" / "bus.py" in modules
    offences = [
        f"{path.relative_to(ROOT)}:{offence}"
        for path in modules
        if path != ENTRY_POINT
        for offence in service_imports(
            path, ".".join(["tandem", *path.parent.relative_to(shared).parts])
        )
    ]
    assert offences == []


def test_the_check_sees_imports_inside_functions_and_relative_ones(tmp_path: Path) -> None:
    module = tmp_path / "module.py"
    module.write_text(
        "import json\n"
        "from . import bus\n"
        "def run():\n"
        "    from tandem.planner import find_task\n"
        "    import tandem.sim.scene\n"
        "    from .. import human\n"
    )
    assert service_imports(module, "tandem.bench") == [
        "4: tandem.planner",
        "4: tandem.planner.find_task",
        "5: tandem.sim.scene",
        "6: tandem.human",
    ]
    # the entry point imports the services' command lines by name, inside build_parser
    assert "tandem.human.demo" in {module for _, module in imported_modules(ENTRY_POINT, "tandem")}
    assert set(SERVICE_COMMANDS.values()) == {
        "tandem.har.cli",
        "tandem.planner.cli",
        "tandem.sim.cli",
    }


def loaded_after(statements: str, heavy: tuple[str, ...]) -> list[str]:
    """Which of the modules ``heavy`` a fresh interpreter has loaded after ``statements``."""
    probe = f"import sys\n{statements}\nprint(*[name for name in {heavy!r} if name in sys.modules])"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    )
    return result.stdout.split()


def test_a_service_start_imports_no_other_command_line() -> None:
    """``tandem run`` builds only the spine's parser: a service does not pay for HAR's
    training (scikit-learn) when it starts."""
    parse = (
        "from tandem.cli import build_parser\nbuild_parser('run').parse_args(['run', 'planner'])"
    )
    assert loaded_after(parse, ("tandem.har.cli", "tandem.sim.cli", "sklearn")) == []
    listed = {
        line.split()[0]
        for line in build_parser(None).format_help().splitlines()[5:]
        if line.startswith("    ")
    }
    assert {"run", "demo", "graph", "har", "sim"} <= listed


def test_the_har_service_loads_only_what_recognition_needs() -> None:
    """Importing the HAR service loads neither training (scikit-learn), filter design
    (scipy.signal), scipy's rotations nor the person model: the package imports names on
    first use and a model file carries its designed filter. Every public name resolves."""
    heavy = ("sklearn", "scipy.signal", "scipy.spatial", "tandem.human", "tandem.har.training")
    assert loaded_after("import tandem.har.service", heavy) == []
    for name in har.__all__:
        assert getattr(har, name) is not None, name
    with pytest.raises(
        AttributeError, match=r"module 'tandem\.har' has no attribute 'Recogniserr'"
    ):
        har.Recogniserr  # noqa: B018 (the attribute access is the test)


def class_names(root: Path) -> dict[str, list[str]]:
    """Every class defined in the modules below ``root`` (nested ones too) -> where."""
    found: dict[str, list[str]] = {}
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                where = f"{path.relative_to(ROOT)}:{node.lineno}"
                found.setdefault(node.name, []).append(where)
    return found


def test_no_two_classes_share_a_name() -> None:
    defined: dict[str, list[str]] = {}
    for folder in ("shared", "services"):
        for name, places in class_names(ROOT / folder).items():
            defined.setdefault(name, []).extend(places)
    assert {"Task", "PlannerState", "ControlTask", "TandemError"} <= defined.keys()
    assert {name: places for name, places in defined.items() if len(places) > 1} == {}


def test_every_error_derives_from_the_root() -> None:
    modules = [
        importlib.import_module(info.name)
        for info in pkgutil.walk_packages(tandem.__path__, "tandem.")
        if not info.name.endswith("__main__")
    ]
    errors = {
        value
        for module in modules
        for value in vars(module).values()
        if isinstance(value, type)
        and issubclass(value, Exception)
        and value.__module__.startswith("tandem.")
        and not value.__name__.startswith("_")  # private: caught where raised, never escapes
    }
    assert len(errors) >= 20
    assert sorted(error.__name__ for error in errors if not issubclass(error, TandemError)) == []
