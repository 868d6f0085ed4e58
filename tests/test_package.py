"""The package as a library: importing it loads the engine and torch, nothing heavier."""

import subprocess
import sys

import pbga_torch as pb

#: What the applications use and the engine must not pull in (torch itself loads tqdm).
APPLICATION_MODULES = ("hydra", "omegaconf", "gymnasium", "mujoco", "tensorboard", "matplotlib", "onnx")


def test_importing_the_package_loads_no_application_dependency():
    code = (
        "import sys, pbga_torch, pbga_torch.core\n"
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({APPLICATION_MODULES!r})))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == "[]"


def test_the_public_api_is_the_engines():
    assert set(pb.__all__) == {*pb.core.__all__, "__version__"}
    assert pb.__version__ and pb.PBGA is pb.core.engine.PBGA
