"""Packaging of ccr_sim (colcon ament_python on ROS 2; pip -e in the venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ccr_sim"

# Executables, "name = module:function". Add a line only once its module exists;
# colcon installs them under lib/ccr_sim/ (setup.cfg), pip under .venv/bin/.
CONSOLE_SCRIPTS: list[str] = [
    "ccr_sim_node = ccr_sim.node:main",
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
    description="Simulated CCR plant node",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
