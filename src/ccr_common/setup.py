"""Packaging of ccr_common (colcon ament_python on ROS 2; pip -e in the venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ccr_common"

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
    description="What every CCR node shares: topic names, QoS, parameter schemas, the runner",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
