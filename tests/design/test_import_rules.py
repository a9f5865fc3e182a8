"""Import rules of the design: core is pure numpy/scipy; bus never pulls torch; nothing outside train does."""

import pkgutil
import subprocess
import sys

import imocap


def _modules(prefix: str) -> list[str]:
    pkg = __import__(prefix, fromlist=["_"])
    return [prefix] + [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix + ".")]


def _imported_after(modules: list[str]) -> set[str]:
    code = f"import sys\nfor m in {modules!r}:\n    __import__(m)\nprint('\\n'.join(sorted(sys.modules)))\n"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return {line.split(".")[0] for line in out.split()}


def test_core_imports_no_bus_runtime_or_torch():
    loaded = _imported_after(_modules("imocap.core"))
    assert not loaded & {"zenoh", "onnxruntime", "torch"}


def test_bus_never_imports_torch():
    loaded = _imported_after(_modules("imocap.bus"))
    assert "torch" not in loaded


def test_nothing_outside_train_imports_torch():
    mods = [m for m in _modules("imocap") if not m.startswith(("imocap.train", "imocap.cli"))]
    assert "torch" not in _imported_after(mods)


def test_version_is_set():
    assert imocap.__version__
