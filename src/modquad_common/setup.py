"""Installation of the ament_python package modquad_common (colcon / ament_python)."""

import os

from setuptools import find_packages, setup

PACKAGE_NAME = "modquad_common"
# One version for the whole repository: VERSION at its root (package.xml repeats it for
# catkin_pkg; test_packaging.py checks that they agree).
REPO_ROOT = os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", "..")
with open(os.path.join(REPO_ROOT, "VERSION"), encoding="utf-8") as version_file:
    VERSION = version_file.read().strip()

setup(
    name=PACKAGE_NAME,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
        ("share/" + PACKAGE_NAME, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="modquad maintainers",
    maintainer_email="maintainers@modquad.dev",
    description="Geometry, physics constants and the ROS boundary shared by modquad packages.",
    license="MIT",
    python_requires=">=3.11",
)
