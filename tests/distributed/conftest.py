"""tests/distributed: its helpers (netns.py, split_graph.py) import as top-level modules, as
tests/'s own do (pytest runs in importlib mode, which puts no test folder on the path)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
