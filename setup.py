"""Build the compiled modules of the stream path (app/streaming/_fastlane.pyx, _tick.pyx).

``_fastlane``: the stream socket's frame path; ``_tick``: a tick's per-row work.
``-ffp-contract=off``: ``_tick`` evaluates the FSR calibration polynomial exactly as numpy
does, so no fused multiply-add may change a rounding.

Everything else is in pyproject.toml. Cython and picows (whose ``picows.pxd`` the module
cimports) come from the build requirements there; picows is pinned to the same release in
the dependencies, because the module is compiled against its object layout.
"""

from Cython.Build import cythonize
from setuptools import Extension, setup

setup(ext_modules=cythonize(
    [Extension("app.streaming._fastlane", ["app/streaming/_fastlane.pyx"]),
     Extension("app.streaming._tick", ["app/streaming/_tick.pyx"],
               extra_compile_args=["-ffp-contract=off"])],
    compiler_directives={"language_level": "3"}))
