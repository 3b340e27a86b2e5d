"""Build the one compiled module, app/streaming/_fastlane.pyx (the stream socket's frame path).

Everything else is in pyproject.toml. Cython and picows (whose ``picows.pxd`` the module
cimports) come from the build requirements there; picows is pinned to the same release in
the dependencies, because the module is compiled against its object layout.
"""

from Cython.Build import cythonize
from setuptools import Extension, setup

setup(ext_modules=cythonize(
    [Extension("app.streaming._fastlane", ["app/streaming/_fastlane.pyx"])],
    compiler_directives={"language_level": "3"}))
