"""The package list of the wheel (everything else is in pyproject.toml).

Every package under ``pinfollow/`` is found, so a new subpackage ships without an edit
here; the two data packages, kept at the top of the repository (``urdf/`` and
``configs/``, mapped in pyproject.toml's ``[tool.setuptools.package-dir]``), are added by
name because a search of ``pinfollow/`` cannot find them.
"""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["pinfollow", "pinfollow.*"]),
        "pinfollow.urdf",
        "pinfollow.configs",
    ]
)
