"""The shipped parameter files and docs/parameters.md are exactly what scripts/params.py writes
from the schemas: a default or a description changed in a schema and not regenerated fails
here, naming the file (`make params` rewrites them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ccr_nodes import ROOT, params_script

OUTPUTS = params_script.outputs()


@pytest.mark.parametrize("path", sorted(OUTPUTS), ids=lambda p: p.as_posix())
def test_generated_file_is_up_to_date(path: Path) -> None:
    shipped = (ROOT / path).read_text()
    expected = OUTPUTS[path]
    if shipped != expected:
        diff = [f"{i + 1}: shipped {a!r}\n{' ' * len(str(i + 1))}  written {b!r}"
                for i, (a, b) in enumerate(zip(shipped.splitlines(), expected.splitlines(),
                                               strict=False)) if a != b][:5]
        pytest.fail(f"{path} differs from what its schema writes (run `make params`):\n"
                    + "\n".join(diff or ["(different length)"]))


def test_every_schema_has_its_file_and_every_config_file_is_listed() -> None:
    """A node parameter file under src/*/config/ that no schema writes would drift unseen."""
    listed = {f.path for f in params_script.FILES}
    shipped = {p.relative_to(ROOT) for p in (ROOT / "src").glob("*/config/*.yaml")
               if "ros__parameters" in p.read_text()}
    assert shipped == listed
    assert len({f.schema_module for f in params_script.FILES}) == len(params_script.FILES)


def test_check_mode_reports_a_stale_file(tmp_path: Path) -> None:
    """`scripts/params.py --check` exits 1 naming a file that differs, 0 when all agree."""
    ok = subprocess.run([sys.executable, str(ROOT / "scripts" / "params.py"), "--check"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert params_script.stale(ROOT) == []
    (tmp_path / "docs").mkdir()
    for path, text in OUTPUTS.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    player = next(f.path for f in params_script.FILES if f.executable == "ccr_player")
    (tmp_path / player).write_text(OUTPUTS[player].replace("rate: 1.0", "rate: 2.0"))
    assert params_script.stale(tmp_path) == [player]
