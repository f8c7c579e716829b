# Installs the Python package from src/ through catkin (catkin_python_setup in CMakeLists.txt).
from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(packages=["multi_arm_planner"], package_dir={"": "src"}))
