from glob import glob

from setuptools import find_packages, setup

package_name = "april_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config/scenes", glob("config/scenes/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="APRIL developers",
    maintainer_email="april@example.org",
    description="APRIL cell simulator: PUMA 560 with six infrared proximity sensors.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "cell_sim = april_sim.sim_node:main",
        ],
    },
)
