"""Packaging of ccr_vicon_bridge (colcon ament_python on ROS 2; pip -e in the venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ccr_vicon_bridge"

# Executables, "name = module:function". Add a line only once its module exists;
# colcon installs them under lib/ccr_vicon_bridge/ (setup.cfg), pip under .venv/bin/.
CONSOLE_SCRIPTS: list[str] = [
    "ccr_vicon_bridge_node = ccr_vicon_bridge.node:main",
    "ccr_vicon_source_node = ccr_vicon_bridge.source_node:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="CCR team",
    maintainer_email="ccr@example.com",
    description="Motion-capture sources and marker-to-midpoint bridge of the CCR",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
