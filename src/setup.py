from setuptools import find_packages, setup

package_name = "auv_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"auv_core": ["scenes/*.yaml", "profiles/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="auv-mpc maintainers",
    maintainer_email="maintainers@auv-mpc.dev",
    description="ROS-free core library of auv-mpc: Falcon AUV models, collision hazard, event-triggered planner MPC, Lyapunov tracker MPC, scenes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [

        ],
    },
)
