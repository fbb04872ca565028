"""Packaging hook: the JSON Schemas users see in the top-level ``data_schemas/`` folder are
installed inside the package as ``pipeline.data_schemas`` (pyproject.toml holds everything else)."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["pipeline*"]), "pipeline.data_schemas"],
    package_dir={"pipeline.data_schemas": "data_schemas"},
)
