"""The code base stays ruff-clean and its type hints check (the configuration of both is in
pyproject.toml)."""

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.timeout(120)
def test_ruff_check_passes() -> None:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.fail("ruff is part of the test extra; install with pip install -e '.[test]'")
    out = subprocess.run([ruff, "check", "--output-format", "concise", "."], cwd=ROOT,
                         capture_output=True, text=True, timeout=100)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.timeout(240)
def test_mypy_passes() -> None:
    if importlib.util.find_spec("mypy") is None:
        pytest.fail("mypy is part of the test extra; install with pip install -e '.[test]'")
    out = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True,
                         text=True, timeout=220)
    assert out.returncode == 0, out.stdout + out.stderr
