from glob import glob

from setuptools import find_packages, setup

package_name = "april_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/cell.yaml"]),
        ("share/" + package_name + "/config/scenes", glob("config/scenes/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="APRIL developers",
    maintainer_email="april@example.org",
    description="Composes the APRIL cell; nothing depends on it.",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "cell = april_bringup.cell:main",
        "demo = april_bringup.demo:main",
        "study = april_bringup.study:main",
    ]},
)
