"""Installation of the ament_python package modquad_common (colcon / ament_python)."""

from glob import glob
import os

from setuptools import find_packages, setup


def data(pattern):
    """Files matching pattern, sorted; skips the dangling links a colcon --symlink-install
    build directory keeps for data files deleted since the last build.
    """
    return sorted(f for f in glob(pattern) if os.path.isfile(f))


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
        ("share/" + PACKAGE_NAME + "/inventories", data("inventories/*.yaml")),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="modquad maintainers",
    maintainer_email="maintainers@modquad.dev",
    description="The shared vehicle model (modules, inventories, flight structures, W, health, "
    "body state), geometry and the ROS boundary of the modquad packages.",
    license="MIT",
    python_requires=">=3.11",
)
