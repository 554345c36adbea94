"""Every node of the stack: executable, node name, schema and shipped parameter file, as
scripts/params.py (which writes those files from the schemas) lists them."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from ccr_common.params import Schema

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


def _load_params_script() -> ModuleType:
    """scripts/params.py (scripts/ is no package), loaded once under its own name."""
    name = "ccr_params_script"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / "params.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the class is built
        spec.loader.exec_module(module)
    return sys.modules[name]


params_script = _load_params_script()


class NodeEntry:
    def __init__(self, f) -> None:
        self.executable: str = f.executable
        self.schema_module: str = f.schema_module
        self.config: Path = ROOT / f.path
        #: keys the file sets besides the schema's (rclpy's own)
        self.extras: set[str] = {e.name for e in f.extras}

    @property
    def schema(self) -> Schema:
        return importlib.import_module(self.schema_module).SCHEMA

    def __repr__(self) -> str:
        return f"NodeEntry({self.executable})"


NODES: tuple[NodeEntry, ...] = tuple(NodeEntry(f) for f in params_script.FILES)


def entry(executable: str) -> NodeEntry:
    return next(e for e in NODES if e.executable == executable)
