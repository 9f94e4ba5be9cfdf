from glob import glob

from setuptools import find_packages, setup

package_name = "auv_planner"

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
    description="Event-triggered MPC path planner node (EMPC); publishes nav_msgs/Path only when it re-solves.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "empc_planner = auv_planner.planner_node:main"
        ],
    },
)
