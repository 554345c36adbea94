"""The hash of the modules that define numba kernels, and whether the compiled cache is stale.

numba keys each cache entry on its own function's file, so a kernel that inlines a kernel of
another file loads the old code after that file changes. scripts/setup.sh therefore empties
the whole cache when this hash moves and stamps it after compiling; the root conftest.py
refuses a test run whose sources no longer match the stamp (pytest run directly after an
edit, without `make setup`), which would otherwise test stale compiled code.

    python scripts/kernel_sources.py    # prints the hash
"""

from __future__ import annotations

import hashlib
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: where setup.sh keeps the hash the cache was compiled from ("<hash>-<requirements hash>")
STAMP = (".ccr-stamps", "kernel-sources")
_IMPORTS_NUMBA = re.compile(r"^(from|import) numba", re.M)


def kernel_files(root: Path = ROOT) -> list[Path]:
    """The non-test modules under src/ that import numba, in byte order of their paths."""
    found = [p for p in (root / "src").rglob("*.py")
             if "/test/" not in p.as_posix() and _IMPORTS_NUMBA.search(p.read_text())]
    return sorted(found, key=lambda p: p.as_posix().encode())


def kernel_sources_hash(root: Path = ROOT) -> str:
    """sha256 over each kernel file's path (relative to root) and contents."""
    h = hashlib.sha256()
    for path in kernel_files(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\n")
        h.update(path.read_bytes())
    return h.hexdigest()


def stale_cache_message(venv: Path, root: Path = ROOT) -> str | None:
    """Why the compiled cache in this venv no longer matches the sources, or None (also None
    when setup.sh never stamped this venv, e.g. a colcon build)."""
    stamp = venv.joinpath(*STAMP)
    if not stamp.is_file():
        return None
    compiled_from = stamp.read_text().strip().split("-")[0]
    if compiled_from == kernel_sources_hash(root):
        return None
    return (f"the numba kernel sources under {root / 'src'} changed since `make setup` compiled "
            f"them (stamp {stamp}); kernels that inline a changed one would run stale code. "
            "Run `make setup` (`make test` does) before pytest.")


if __name__ == "__main__":
    print(kernel_sources_hash(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT))
