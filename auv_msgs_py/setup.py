from setuptools import find_packages, setup

package_name = "auv_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="auv-mpc maintainers",
    maintainer_email="maintainers@auv-mpc.dev",
    description="Conversions between auv_core types and standard ROS 2 messages; topic names, QoS profiles, frame ids and input validation of auv-mpc; node processes and graph probing; rosbag2 reading.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [

        ],
    },
)
