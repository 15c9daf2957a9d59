"""ament_python package definition for fingertip_sim (colcon build, or pip install into a venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "fingertip_sim"
PYTHON_REQUIRES = ["numpy", "numba", "scipy", "matplotlib", "mcap", "PyYAML", "tqdm"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/experiments", glob("config/experiments/*.yaml")),
        (f"share/{PACKAGE}/config/presets", glob("config/presets/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.xml")),
    ],
    # the Python libraries the code imports (colcon builds with --no-deps; the ROS packages come from the ROS
    # installation or the ros-jazzy-* wheels, see requirements.in)
    install_requires=["setuptools", *PYTHON_REQUIRES],
    zip_safe=True,
    maintainer="fingertip_sim maintainers",
    maintainer_email="maintainers@fingertip-sim.dev",
    description="Simulated soft-fingertip tactile sensor node (stick-slip contact model).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "fingertip_node = fingertip_sim.ros.lifecycle:run_node",  # signals first, then the heavy imports
            "fingertip_hand = fingertip_sim.ros.lifecycle:run_hand",  # several fingertips, one physics thread
            "fingertip_replay = fingertip_sim.ros.replay:main",
            "grasp_controller = fingertip_sim.ros.grasp_controller:main",
            "fingertip-sim = fingertip_sim.cli:main",
        ],
    },
)
