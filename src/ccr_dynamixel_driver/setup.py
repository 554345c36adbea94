"""Packaging of ccr_dynamixel_driver (colcon ament_python on ROS 2; pip -e in the venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ccr_dynamixel_driver"

# Executables, "name = module:function". Add a line only once its module exists;
# colcon installs them under lib/ccr_dynamixel_driver/ (setup.cfg), pip under .venv/bin/.
CONSOLE_SCRIPTS: list[str] = [
    "ccr_dynamixel_driver_node = ccr_dynamixel_driver.node:main",
    "ccr_dynamixel_emulator = ccr_dynamixel_driver.emulator_cli:main",
    "ccr_dynamixel_emulator_node = ccr_dynamixel_driver.emulator_node:main",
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
    description="Dynamixel AX-12A tendon-servo driver and bus emulator",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
