"""Build of the compiled core (``modeshift._core``, from ``src/modeshift/csrc``); the metadata is in pyproject.toml.

The core's C files are compiled side by side, one compiler process per core (``MODESHIFT_BUILD_JOBS`` sets how
many), and linked as setuptools links them: the same objects and the same module as one after the other.
"""

import os
from concurrent.futures import ThreadPoolExecutor

from setuptools import setup
from setuptools.command.build_ext import build_ext


def _jobs() -> int:
    value = os.environ.get("MODESHIFT_BUILD_JOBS", "")
    if value:
        if not value.isdigit() or int(value) < 1:
            raise SystemExit(f"MODESHIFT_BUILD_JOBS: {value!r} is not a whole number >= 1")
        return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class BuildExtSideBySide(build_ext):
    """setuptools' ``build_ext``, with each extension's sources compiled in parallel: the compiler's own
    ``compile`` once per source, in threads that each wait on their compiler process."""

    def build_extension(self, ext):
        compiler = self.compiler
        one_by_one = compiler.compile
        jobs = _jobs()

        def compile_side_by_side(sources, output_dir=None, **kw):
            if jobs == 1 or len(sources) < 2:
                return one_by_one(sources, output_dir=output_dir, **kw)
            for obj in compiler.object_filenames(sources, output_dir=output_dir):
                self.mkpath(os.path.dirname(obj) or ".")  # every folder made before the threads start
            with ThreadPoolExecutor(jobs) as pool:
                parts = list(pool.map(lambda src: one_by_one([src], output_dir=output_dir, **kw), sources))
            return [obj for part in parts for obj in part]

        compiler.compile = compile_side_by_side
        try:
            super().build_extension(ext)
        finally:
            del compiler.compile


setup(cffi_modules=["src/modeshift/csrc/build_core.py:make_builder"], cmdclass={"build_ext": BuildExtSideBySide})
