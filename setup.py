"""setup.py for colcon's ament_python build; the project metadata lives in pyproject.toml.

Adds what a ROS 2 install needs beside the Python packages: the ament resource-index marker,
package.xml, the params/phantom YAML and the shipped data/ under share/palpation_ros/ (where
palpation_ros.config.config_dir() and data_dir() find them as <sys.prefix>/share/palpation_ros/config
and .../data), and maps the top-level nodes/ folder to the subpackage palpation_ros.nodes.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "palpation_ros"

setup(
    # The pyproject.toml requires-python, given here as a plain string (see the note there).
    python_requires=">=3.11,<3.12",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]) + [f"{PACKAGE}.nodes"],
    package_dir={f"{PACKAGE}.nodes": "nodes"},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.json") + glob("config/*.xml"))),  # params, the Foxglove layout, the Fast DDS profiles
        (f"share/{PACKAGE}/config/phantoms", sorted(glob("config/phantoms/*.yaml"))),
        (f"share/{PACKAGE}/data/heart", sorted(glob("data/heart/*"))),
    ],
)
