from glob import glob

from setuptools import find_packages, setup

package_name = "auv_sim"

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
    description="Falcon AUV plant simulator node with moving circular obstacles; publishes odometry, obstacles and /clock.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "auv_sim_node = auv_sim.sim_node:main",
            "auv_fleet_sim_node = auv_sim.fleet_sim_node:main",
        ],
    },
)
