from glob import glob

from setuptools import find_packages, setup

package_name = "april_recognition"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/examples", glob("examples/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="APRIL developers",
    maintainer_email="april@example.org",
    description="APRIL recognition of objects by constraints between sensed features.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recognition_node = april_recognition.recognition_node:main",
            "recognize = april_recognition.cli:main",
            "recognize_server = april_recognition.recognize_server:main",
        ],
    },
)
