from glob import glob

from setuptools import find_packages, setup

package_name = "auv_tracker"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="auv-mpc maintainers",
    maintainer_email="maintainers@auv-mpc.dev",
    description="Lyapunov-based MPC trajectory tracker node (LMPC with integral sliding-mode fallback); publishes geometry_msgs/WrenchStamped.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "lmpc_tracker = auv_tracker.tracker_node:main"
        ],
    },
)
