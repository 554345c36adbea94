"""colcon builds the whole workspace, and the result is what `ros2 run` relies on.

The build goes into a temporary directory, with the venv standing in for /opt/ros/jazzy
(AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH = the venv, as `source setup.bash` would set).
It builds ccr_msgs too, so the CMakeLists is exercised under colcon as well as under the
plain CMake build of `make setup`.
"""

from __future__ import annotations

import configparser
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ros_helpers import REPO_ROOT

SRC = REPO_ROOT / "src"
PYVER = f"python{sys.version_info.major}.{sys.version_info.minor}"


def _build_type(pkg_dir: Path) -> str:
    return ET.parse(pkg_dir / "package.xml").getroot().findtext("export/build_type", "")


PACKAGES = sorted(p.parent.name for p in SRC.glob("*/package.xml"))
PY_PACKAGES = [p for p in PACKAGES if _build_type(SRC / p) == "ament_python"]


def _console_scripts(egg_info: Path) -> set[str]:
    cp = configparser.ConfigParser()
    cp.read(egg_info / "entry_points.txt")
    return set(cp["console_scripts"]) if cp.has_section("console_scripts") else set()


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("colcon")
    venv = Path(sys.prefix)
    env = dict(os.environ)
    env.update(
        PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}",
        VIRTUAL_ENV=str(venv),
        AMENT_PREFIX_PATH=str(venv),
        CMAKE_PREFIX_PATH=str(venv),
        COLCON_HOME=str(tmp / "colcon_home"),  # no user defaults/mixins change the build
    )
    cmd = [
        str(venv / "bin" / "colcon"), "--log-base", str(tmp / "log"),
        "build", "--base-paths", str(SRC),
        "--build-base", str(tmp / "build"), "--install-base", str(tmp / "install"),
        "--event-handlers", "console_direct-",
        "--cmake-args", "-DBUILD_TESTING=OFF", f"-DPython3_EXECUTABLE={sys.executable}",
    ]
    proc = subprocess.run(
        cmd, cwd=tmp, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=600, check=False,
    )
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-6000:]
    assert f"Summary: {len(PACKAGES)} packages finished" in proc.stdout, proc.stdout[-3000:]
    return tmp / "install"


def test_workspace_has_all_packages() -> None:
    assert "ccr_msgs" in PACKAGES and _build_type(SRC / "ccr_msgs") == "ament_cmake"
    assert set(PY_PACKAGES) >= {
        "ccr_model", "ccr_common", "ccr_controller", "ccr_sim", "ccr_vicon_bridge",
        "ccr_dynamixel_driver", "ccr_bringup",
    }


@pytest.mark.slow
@pytest.mark.parametrize("pkg", PACKAGES)
def test_registered_in_ament_index(colcon_install: Path, pkg: str, monkeypatch) -> None:
    marker = colcon_install / pkg / "share/ament_index/resource_index/packages" / pkg
    assert marker.is_file()
    assert (colcon_install / pkg / "share" / pkg / "package.xml").is_file()
    # the lookup `ros2 run` does: package name -> prefix through AMENT_PREFIX_PATH
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv(
        "AMENT_PREFIX_PATH", os.pathsep.join(str(colcon_install / p) for p in PACKAGES)
    )
    assert Path(get_package_prefix(pkg)) == colcon_install / pkg
    assert Path(get_package_share_directory(pkg)) == colcon_install / pkg / "share" / pkg


@pytest.mark.slow
@pytest.mark.parametrize("pkg", PY_PACKAGES)
def test_executables_under_lib_pkg(colcon_install: Path, pkg: str) -> None:
    egg_infos = list((colcon_install / pkg / "lib" / PYVER / "site-packages").glob(
        f"{pkg}-*.egg-info"
    ))
    assert len(egg_infos) == 1, egg_infos
    declared = _console_scripts(egg_infos[0])
    lib = colcon_install / pkg / "lib" / pkg
    present = {p.name for p in lib.iterdir()} if lib.is_dir() else set()
    assert present == declared, f"lib/{pkg}/ has {present}, setup.py declares {declared}"
    for name in declared:
        exe = lib / name
        assert os.access(exe, os.X_OK), exe
        assert exe.read_text().startswith("#!"), exe
        # and the venv has the same executable (make setup installed the same setup.py)
        assert (Path(sys.prefix) / "bin" / name).is_file(), f"{name} missing in .venv/bin"
    # config files land in share/<pkg>/config
    for cfg in (SRC / pkg / "config").glob("*.yaml"):
        assert (colcon_install / pkg / "share" / pkg / "config" / cfg.name).is_file()


@pytest.mark.slow
def test_colcon_built_messages_import(colcon_install: Path) -> None:
    site = colcon_install / "ccr_msgs" / "lib" / PYVER / "site-packages"
    assert (site / "ccr_msgs" / "msg" / "_tendon_command.py").is_file()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(site)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        [str(colcon_install / "ccr_msgs" / "lib"), env.get("LD_LIBRARY_PATH", "")]
    )
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)  # let the venv hook set its libs again
    code = (
        "import ccr_msgs, ccr_msgs.msg as m\n"
        "from rclpy.serialization import serialize_message, deserialize_message\n"
        "t = m.TendonCommand(names=['u1'], tension=[-3.25])\n"
        "b = deserialize_message(serialize_message(t), m.TendonCommand)\n"
        "print(ccr_msgs.__file__, list(b.tension))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
        check=False, stdin=subprocess.DEVNULL,
    )
    assert out.returncode == 0, out.stderr
    path, tension = out.stdout.split(" ", 1)
    assert Path(path).is_relative_to(site)
    assert tension.strip() == "[-3.25]"


@pytest.mark.slow
@pytest.mark.parametrize("pkg, module, function, name", [
    ("ccr_model", "ccr_model.config", "default_system_path", "config/ccr_two_arm.yaml"),
    ("ccr_sim", "ccr_sim.params", "default_param_file", "config/sim.yaml"),
    ("ccr_bringup", "ccr_bringup.launch_cli", "shipped_graph_dir", "graphs"),
])
def test_colcon_installed_packages_find_their_config(colcon_install: Path, pkg: str, module: str,
                                                     function: str, name: str) -> None:
    """From a colcon install the shipped config and launch files come from share/<pkg>/."""
    sites = [colcon_install / p / "lib" / PYVER / "site-packages" for p in PY_PACKAGES]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(s) for s in sites)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    code = (f"import sys; sys.path[:0] = {[str(s) for s in sites]!r}\n"
            f"import {module} as m; print(m.__file__); print(m.{function}())\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=False, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr
    module_file, found = out.stdout.split()[-2:]
    assert Path(module_file).is_relative_to(colcon_install / pkg)
    assert Path(found) == colcon_install / pkg / "share" / pkg / name
    assert Path(found).exists()
    if name == "graphs":  # the graph files ccr-launch and ccr.launch.py read
        assert {"sim.graph.yaml", "sim_rig.graph.yaml", "hardware.graph.yaml"} <= {
            f.name for f in Path(found).iterdir()}
        # launch/ holds only the ROS launch file, nothing ROS tools would take for launch YAML
        launch = Path(found).parent / "launch"
        assert (launch / "ccr.launch.py").is_file()
        assert not [f.name for f in launch.iterdir() if f.suffix in (".yaml", ".yml", ".xml")]
