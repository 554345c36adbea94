"""Packaging of ccr_bringup (colcon ament_python on ROS 2; pip -e in the venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ccr_bringup"

# Executables, "name = module:function". Add a line only once its module exists;
# colcon installs them under lib/ccr_bringup/ (setup.cfg), pip under .venv/bin/.
CONSOLE_SCRIPTS: list[str] = [
    "ccr_recorder = ccr_bringup.recorder_node:main",
    "ccr_player = ccr_bringup.player_node:main",
    "ccr_container = ccr_bringup.container:main",
    "ccr-launch = ccr_bringup.launch_cli:main",
    "ccr-analyze = ccr_bringup.analyze_cli:main",
    "ccr-experiment = ccr_bringup.experiment_cli:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        # parameters, and the viewer layouts (Foxglove .json, RViz .rviz)
        ("share/" + PACKAGE + "/config",
         sorted(glob("config/*.yaml") + glob("config/*.json") + glob("config/*.rviz"))),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
        # the graph descriptions (launch_file.py's form, not ROS launch YAML)
        ("share/" + PACKAGE + "/graphs", sorted(glob("graphs/*.graph.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="CCR team",
    maintainer_email="ccr@example.com",
    description="Launch, recording, replay and analysis tools of the CCR stack",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
