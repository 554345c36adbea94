"""scripts/kernel_sources.py: the kernel-source hash setup.sh stamps, and the stale-cache check
the root conftest.py runs before every test session."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "kernel_sources.py"


@pytest.fixture(scope="module")
def ks():
    spec = importlib.util.spec_from_file_location("kernel_sources_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tree(root: Path) -> None:
    (root / "src" / "pkg" / "pkg").mkdir(parents=True)
    (root / "src" / "pkg" / "test").mkdir()
    (root / "src" / "pkg" / "pkg" / "kern.py").write_text("import numpy\nfrom numba import njit\n")
    (root / "src" / "pkg" / "pkg" / "plain.py").write_text("x = 1  # mentions numba only here\n")
    (root / "src" / "pkg" / "test" / "test_k.py").write_text("from numba import njit\n")


def test_only_non_test_modules_importing_numba_count(ks, tmp_path: Path) -> None:
    _tree(tmp_path)
    assert ks.kernel_files(tmp_path) == [tmp_path / "src" / "pkg" / "pkg" / "kern.py"]
    before = ks.kernel_sources_hash(tmp_path)
    (tmp_path / "src" / "pkg" / "pkg" / "plain.py").write_text("x = 2\n")
    (tmp_path / "src" / "pkg" / "test" / "test_k.py").write_text("from numba import jit\n")
    assert ks.kernel_sources_hash(tmp_path) == before
    (tmp_path / "src" / "pkg" / "pkg" / "kern.py").write_text("from numba import njit\n")
    assert ks.kernel_sources_hash(tmp_path) != before


def test_stale_cache_message(ks, tmp_path: Path) -> None:
    _tree(tmp_path)
    venv = tmp_path / "venv"
    assert ks.stale_cache_message(venv, tmp_path) is None  # never stamped: no opinion
    stamp = venv.joinpath(*ks.STAMP)
    stamp.parent.mkdir(parents=True)
    stamp.write_text(f"{ks.kernel_sources_hash(tmp_path)}-req-py3.11\n")
    assert ks.stale_cache_message(venv, tmp_path) is None
    (tmp_path / "src" / "pkg" / "pkg" / "kern.py").write_text("from numba import njit  # x\n")
    message = ks.stale_cache_message(venv, tmp_path)
    assert message is not None and "make setup" in message and str(stamp) in message


def test_the_command_prints_the_hash_and_this_checkout_is_current(ks) -> None:
    out = subprocess.run([sys.executable, str(SCRIPT), str(ROOT)], capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == ks.kernel_sources_hash(ROOT) and len(out) == 64
    # this session got past conftest's check, so a stamped venv matches the sources
    assert ks.stale_cache_message(Path(sys.prefix)) is None
