"""Static checks of the workspace layout and of what `make setup` installed."""

from __future__ import annotations

import ast
import configparser
import importlib.metadata as md
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ros_helpers import REPO_ROOT

SRC = REPO_ROOT / "src"
PY_PACKAGES = [
    "ccr_model", "ccr_common", "ccr_controller", "ccr_sim", "ccr_vicon_bridge",
    "ccr_dynamixel_driver", "ccr_bringup",
]
#: packages without shipped configuration
NO_CONFIG = {"ccr_common"}


def _package_xml(pkg: str) -> ET.Element:
    return ET.parse(SRC / pkg / "package.xml").getroot()


def _deps(root: ET.Element) -> set[str]:
    tags = ("depend", "exec_depend", "build_depend", "build_export_depend", "test_depend")
    return {e.text.strip() for t in tags for e in root.findall(t) if e.text}


def _console_scripts(pkg: str) -> list[md.EntryPoint]:
    return [ep for ep in md.distribution(pkg).entry_points if ep.group == "console_scripts"]


@pytest.mark.parametrize("pkg", PY_PACKAGES)
def test_ament_python_layout(pkg: str) -> None:
    d = SRC / pkg
    root = _package_xml(pkg)
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"
    assert (d / "resource" / pkg).is_file()  # ament index marker
    assert (d / pkg / "__init__.py").is_file()
    assert (d / "config").is_dir() or pkg in NO_CONFIG
    cfg = configparser.ConfigParser()
    cfg.read(d / "setup.cfg")
    assert cfg.get("develop", "script_dir") == f"$base/lib/{pkg}"
    assert cfg.get("install", "install_scripts") == f"$base/lib/{pkg}"
    setup_py = (d / "setup.py").read_text()
    for needle in ("share/ament_index/resource_index/packages", '"package.xml"', "config/*.yaml"):
        assert needle in setup_py, f"{pkg}/setup.py does not install {needle}"


def test_ccr_msgs_layout() -> None:
    root = _package_xml("ccr_msgs")
    assert root.get("format") == "3"
    assert root.findtext("export/build_type") == "ament_cmake"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert {"std_msgs", "geometry_msgs"} <= _deps(root)
    msgs = {p.stem for p in (SRC / "ccr_msgs" / "msg").glob("*.msg")}
    cmake = (SRC / "ccr_msgs" / "CMakeLists.txt").read_text()
    for name in msgs:
        assert f'"msg/{name}.msg"' in cmake, f"{name}.msg not in rosidl_generate_interfaces"


def test_ccr_model_does_not_use_ros() -> None:
    assert "rclpy" not in _deps(_package_xml("ccr_model"))
    offenders = []
    for path in (SRC / "ccr_model").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path}:{node.lineno}" for n in names
                          if n.split(".")[0] in ("rclpy", "ccr_msgs")]
    assert not offenders, offenders


def test_ccr_model_holds_no_topic_names() -> None:
    """Topic names live in ccr_common.topics; the model knows nothing of the ROS graph."""
    topic = re.compile(r"^/(ccr/|clock$|diagnostics$)")
    found = [f"{path}:{node.lineno}: {node.value!r}"
             for path in (SRC / "ccr_model").rglob("*.py")
             for node in ast.walk(ast.parse(path.read_text(), filename=str(path)))
             if isinstance(node, ast.Constant) and isinstance(node.value, str)
             and topic.match(node.value)]
    assert not found, found
    assert not (SRC / "ccr_model" / "ccr_model" / "topics.py").exists()


@pytest.mark.parametrize("pkg", PY_PACKAGES)
def test_installed_editable_from_this_tree(pkg: str) -> None:
    mod = __import__(pkg)
    assert Path(mod.__file__).resolve().is_relative_to(SRC / pkg), mod.__file__


@pytest.mark.parametrize("pkg", PY_PACKAGES)
def test_console_scripts_resolve(pkg: str) -> None:
    """Every declared executable is in .venv/bin and its module:function exists."""
    for ep in _console_scripts(pkg):
        assert ep.value.split(".")[0] == pkg, f"{ep.name} points outside {pkg}: {ep.value}"
        assert (Path(sys.prefix) / "bin" / ep.name).is_file(), ep.name
        func = ep.load()
        assert callable(func), ep.value


def test_executable_names_unique() -> None:
    names = [ep.name for pkg in PY_PACKAGES for ep in _console_scripts(pkg)]
    assert len(names) == len(set(names)), sorted(names)
