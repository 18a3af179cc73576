"""Build hook: the examples package (robots/) ships its data files, not its scripts.

Everything else about the build is in pyproject.toml.
"""

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPy(build_py):
    """``grasp_planner.examples`` maps to robots/, whose scripts regenerate the examples
    from a checkout (generate_examples.py, make_mesh.py): keep them out of the package."""

    def find_package_modules(self, package, package_dir):
        modules = super().find_package_modules(package, package_dir)
        if package == "grasp_planner.examples":
            return []
        return modules


setup(cmdclass={"build_py": BuildPy})
