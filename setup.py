"""ament_python package dobc_ros; also a plain pip-installable distribution.

On a ROS 2 distro, rclpy and the message packages come from the distro, so they
are not in install_requires. On a machine without a distro, install the ROS 2
wheels with the ``ros`` extra (Kilted) or ``ros-jazzy`` extra (Jazzy).
"""

from glob import glob

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

PACKAGE = "dobc_ros"
NODES = ["plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator", "mujoco_robot",
         "receding_controller"]
ROS_WHEELS = ["rclpy", "rmw-fastrtps-cpp", "std-msgs", "geometry-msgs", "sensor-msgs", "diagnostic-msgs", "rosgraph-msgs"]

class BuildPyWithConfigs(build_py):
    """Also copy config/*.yaml and *.xml into the package (dobc_ros/config/): a wheel then carries its default scenario
    and the Fast DDS profile of ``--transport udp-loopback``."""

    def run(self):
        super().run()
        if not getattr(self, "editable_mode", False):  # an editable install reads config/ of the checkout
            target = f"{self.build_lib}/{PACKAGE}/config"
            self.mkpath(target)
            for path in glob("config/*.yaml") + glob("config/*.xml"):
                self.copy_file(path, target)


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/models", glob("models/*.urdf") + glob("models/*.xml")),
    ],
    package_data={PACKAGE: ["py.typed"]},
    python_requires=">=3.10",
    install_requires=["setuptools", "numpy", "PyYAML", "matplotlib"],
    extras_require={
        "ros": [f"ros-{w}" for w in ROS_WHEELS],
        "ros-jazzy": [f"ros-jazzy-{w}" for w in ROS_WHEELS],
        "bag": ["rosbags>=0.10", "mcap-ros2-support"],
        "dask": ["dask[distributed]"],
        "progress": ["tqdm"],
        "fast": ["numba"],
        "robots": ["pin", "mujoco"],
        "analysis": ["casadi"],
        "test": ["pytest", "pytest-timeout", "pytest-rerunfailures", "pytest-xdist", "ruff", "mypy", "types-PyYAML", "rosbags>=0.10", "mcap-ros2-support",
                 "colcon-common-extensions", "dask[distributed]", "py-spy", "numba"],
    },
    zip_safe=True,
    maintainer="dobc_ros developers",
    maintainer_email="dobc-ros@example.org",
    description="DOBC adaptive fuzzy tracking control (Chen, Chen & Wu 2014) on ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    cmdclass={"build_py": BuildPyWithConfigs},
    entry_points={
        "console_scripts": [f"{node} = {PACKAGE}.nodes.{node}:main" for node in NODES] + [
            f"composed = {PACKAGE}.nodes.composed:main",
            f"composed_receding = {PACKAGE}.nodes.composed_receding:main",
            "dobc-sim = dobc_ros.sim:main",
            "dobc-launch = dobc_ros.launcher:main",
            "dobc-compare = dobc_ros.compare:main",
            "dobc-montecarlo = dobc_ros.montecarlo:main",
            "dobc-bound = dobc_ros.bound:main",
            "msg-tools = msg_tools.cli:main",
        ],
    },
)
