from glob import glob

from setuptools import find_packages, setup

package_name = "april_description"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="APRIL developers",
    maintainer_email="april@example.org",
    description="The APRIL cell described once: PUMA 560 kinematics and URDF, gripper and "
    "sensor layout, object model library, graph names.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "puma560_urdf = april_description.urdf:main",
        ],
    },
)
