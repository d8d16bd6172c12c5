"""Build of the optional compiled kernels (``tilenode/core/_kernels.pyx``,
``tilenode/hardware/_motor_kernels.pyx``); the rest of the
package's metadata is in pyproject.toml. Without a C compiler the build goes on without
them and the tiles run the same arithmetic in Python."""

from Cython.Build import cythonize
from setuptools import Extension, setup

# -ffp-contract=off: no fused multiply-adds, so the kernels round as Python does
kernels = [Extension(name, [name.replace(".", "/") + ".pyx"],
                     extra_compile_args=["-ffp-contract=off"], optional=True)
           for name in ("tilenode.core._kernels", "tilenode.hardware._motor_kernels")]
setup(ext_modules=cythonize(kernels, language_level=3, quiet=True))
