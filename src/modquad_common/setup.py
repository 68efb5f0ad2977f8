"""Installation of the ament_python package modquad_common (colcon / ament_python)."""
from setuptools import find_packages, setup

PACKAGE_NAME = 'modquad_common'

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
        ('share/' + PACKAGE_NAME, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='modquad maintainers',
    maintainer_email='maintainers@modquad.dev',
    description='Geometry, physics constants and the ROS boundary shared by modquad packages.',
    license='MIT',
    python_requires='>=3.11',
)
