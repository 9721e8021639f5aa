"""Build of the compiled core (``modeshift._core``, from ``src/modeshift/csrc``); the metadata is in pyproject.toml."""

from setuptools import setup

setup(cffi_modules=["src/modeshift/csrc/build_core.py:make_builder"])
