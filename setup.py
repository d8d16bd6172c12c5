"""Build of the optional compiled kernels (``tilenode/core/_kernels.pyx``); the rest of the
package's metadata is in pyproject.toml. Without a C compiler the build goes on without
them and the tiles run the same arithmetic in Python."""

from Cython.Build import cythonize
from setuptools import Extension, setup

# -ffp-contract=off: no fused multiply-adds, so the kernels round as Python does
kernels = Extension("tilenode.core._kernels", ["tilenode/core/_kernels.pyx"],
                    extra_compile_args=["-ffp-contract=off"], optional=True)
setup(ext_modules=cythonize([kernels], language_level=3, quiet=True))
