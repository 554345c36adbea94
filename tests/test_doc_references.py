"""The docs name modules, attributes and files of the code as they are: every `ccr_pkg.module`
(or `.attr`) reference in docs/ and the READMEs imports, and every ccr_pkg/path.py file they
name exists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([*ROOT.glob("docs/*.md"), *ROOT.glob("src/*/README.md"), ROOT / "README.md"])
PACKAGES = "model|common|controller|sim|vicon_bridge|dynamixel_driver|bringup"
DOTTED = re.compile(rf"`(ccr_(?:{PACKAGES})(?:\.[A-Za-z_]\w*)+)`")
PATH = re.compile(rf"(?<![\w/.])((?:src/)?(ccr_(?:{PACKAGES}))/((?:\w+/)*\w+\.(?:py|yaml)))")


def resolves(ref: str) -> bool:
    """The longest importable module prefix of ``ref``, then attributes for the rest."""
    parts = ref.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_named_module_and_file_exists(doc: Path) -> None:
    text = doc.read_text()
    missing = [ref for ref in DOTTED.findall(text) if not resolves(ref)]
    for full, pkg, rest in PATH.findall(text):
        where = [ROOT / "src" / pkg / rest, ROOT / "src" / pkg / pkg / rest, doc.parent / full]
        if not any(p.exists() for p in where):
            missing.append(full)
    assert not missing, f"{doc.relative_to(ROOT)} names what the code does not have: {missing}"


def test_the_check_sees_a_module_that_is_gone() -> None:
    assert resolves("ccr_common.topics.CHAIN_ESTIMATE")
    assert not resolves("ccr_model.topics.CHAIN_ESTIMATE")
    assert not resolves("ccr_common.topics.NO_SUCH_TOPIC")
