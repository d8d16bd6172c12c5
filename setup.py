"""Build of the optional compiled kernels (``tilenode/core/_kernels.pyx``,
``tilenode/node/_node_kernels.pyx``, ``tilenode/hardware/_motor_kernels.pyx``: the tiles'
per-tick arithmetic, the same bits as the Python); the package's metadata is in
pyproject.toml. Without Cython or a C compiler the install goes on without them, and the
tiles run the same arithmetic in Python."""

from setuptools import Extension, setup

try:
    from Cython.Build import cythonize
except ImportError:  # a build without isolation on a host without Cython
    print("Cython not found: installing without the compiled kernels")
    ext_modules = []
else:
    # -ffp-contract=off: no fused multiply-adds, so the kernels round as Python does
    ext_modules = cythonize(
        [Extension(name, [name.replace(".", "/") + ".pyx"],
                   extra_compile_args=["-ffp-contract=off"])
         for name in ("tilenode.core._kernels", "tilenode.node._node_kernels",
                      "tilenode.hardware._motor_kernels")],
        language_level=3, quiet=True)
    for ext in ext_modules:
        ext.optional = True  # a failed compile skips the kernel (cythonize drops the flag)
setup(ext_modules=ext_modules)
