"""The package as a library: its public names, and importing it loads the engine and torch,
nothing heavier, through an engine whose modules import one another without a circle."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import pbga_torch as pb

#: What the applications use and the engine must not pull in (torch itself loads tqdm).
APPLICATION_MODULES = ("hydra", "omegaconf", "gymnasium", "mujoco", "tensorboard", "matplotlib", "onnx")
#: What a user of the engine handles: the library example's names and what they return.
TOP_LEVEL = {
    "PBGA",
    "Architecture",
    "GenerationStats",
    "OnlineWorldModel",
    "PBGAConfig",
    "ScaledModel",
    "ShortTermMemory",
    "WorldModel",
    "__version__",
}
CORE = Path(pb.core.__file__).parent


def test_importing_the_package_loads_no_application_dependency():
    code = (
        "import sys, pbga_torch, pbga_torch.core\n"
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({APPLICATION_MODULES!r})))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == "[]"


def test_the_top_level_names_are_what_a_library_user_handles():
    assert set(pb.__all__) == TOP_LEVEL
    assert pb.__version__ and pb.PBGA is pb.core.engine.PBGA


@pytest.mark.parametrize("package", [pb, pb.core], ids=["pbga_torch", "pbga_torch.core"])
def test_every_exported_name_exists(package):
    assert len(set(package.__all__)) == len(package.__all__)
    assert [name for name in package.__all__ if not hasattr(package, name)] == []


def core_imports() -> dict[str, set[str]]:
    """Each module of :mod:`pbga_torch.core` and the modules of the package it imports,
    imports inside functions and under ``TYPE_CHECKING`` included; ``from package import
    module`` counts as an import of that module."""
    graph = {}
    for path in sorted(CORE.glob("*.py")):
        name = "pbga_torch.core" if path.stem == "__init__" else f"pbga_torch.core.{path.stem}"
        imported = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                module = importlib.util.resolve_name("." * node.level + node.module, "pbga_torch.core")
                for alias in node.names:
                    submodule = module == "pbga_torch.core" and (CORE / f"{alias.name}.py").exists()
                    imported.add(f"{module}.{alias.name}" if submodule else module)
        graph[name] = {module for module in imported if module.startswith("pbga_torch.core")}
    return graph


def test_the_onnx_export_imports_no_model_module():
    assert core_imports()["pbga_torch.core.onnx_graph"] == {"pbga_torch.core.atomic_files"}
    assert core_imports()["pbga_torch.core.atomic_files"] == set()


def test_the_engines_modules_import_one_another_without_a_circle():
    graph = core_imports()
    assert "pbga_torch.core.engine" in graph
    done: set[str] = set()

    def visit(module: str, path: list[str]) -> None:
        if module in path:
            pytest.fail(f"import circle: {' -> '.join([*path[path.index(module) :], module])}")
        if module not in done:
            for imported in sorted(graph.get(module, ())):
                visit(imported, [*path, module])
            done.add(module)

    for module in graph:
        visit(module, [])
