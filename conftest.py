"""Root pytest configuration, shared by tests/ and every src/<pkg>/test/.

- Each test run gets one random ROS_DOMAIN_ID (see ros_helpers.DOMAIN_ID_RANGES) and
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in os.environ, set before any test module is
  imported, so in-process nodes and child processes of this run only see each other.
  CCR_TEST_ROS_DOMAIN_ID pins the id (for debugging a run with a ROS tool beside it).
- ``spawn`` starts processes in their own process group and kills every group it
  started when the test ends, pass or fail.
- A run whose numba kernel sources changed since `make setup` compiled them stops at once
  (scripts/kernel_sources.py): it would test stale compiled code.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "tests"))

from ros_helpers import NodeProcess, group_alive, pick_domain_id, start_process  # noqa: E402

_SAVED_ENV: dict[str, str | None] = {}


def _stale_kernel_cache() -> str | None:
    path = Path(__file__).resolve().parent / "scripts" / "kernel_sources.py"
    spec = importlib.util.spec_from_file_location("kernel_sources", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.stale_cache_message(Path(sys.prefix))


def pytest_configure(config: pytest.Config) -> None:
    stale = _stale_kernel_cache()
    if stale is not None:
        pytest.exit(stale, returncode=pytest.ExitCode.USAGE_ERROR)
    domain = os.environ.get("CCR_TEST_ROS_DOMAIN_ID") or str(pick_domain_id())
    for key, value in (("ROS_DOMAIN_ID", domain), ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")):
        _SAVED_ENV.setdefault(key, os.environ.get(key))
        os.environ[key] = value


def pytest_unconfigure(config: pytest.Config) -> None:
    for key, value in _SAVED_ENV.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}"
    )


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """This run's ROS domain id (already in os.environ for this process and its children)."""
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    return int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture
def spawn(ros_domain_id: int) -> Iterator:
    """Factory: ``spawn(cmd, name=..., extra_env=..., cwd=...) -> NodeProcess``.

    Every process it started has its whole process group killed at teardown; the
    fixture then checks that none of those groups is left.
    """
    started: list[NodeProcess] = []

    def _spawn(cmd, **kwargs) -> NodeProcess:
        proc = start_process(cmd, **kwargs)
        started.append(proc)
        return proc

    yield _spawn
    for proc in reversed(started):
        proc.kill()
    leftovers = [p.name for p in started if group_alive(p.pgid)]
    assert not leftovers, f"process groups still alive after teardown: {leftovers}"
