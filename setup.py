"""Build the optional native fast path (butterfly_mj/mujoco/_native.c); everything else is in
pyproject.toml. The extension is optional: without a C compiler the package installs and runs
the same episodes in Python (butterfly_mj.mujoco.native)."""

import os

from setuptools import Extension, setup


def _mujoco_include() -> list[str]:
    try:
        import mujoco  # the build environment's mujoco (pyproject's build requirements)
    except ImportError:
        return []
    return [os.path.join(os.path.dirname(mujoco.__file__), "include")]


setup(
    ext_modules=[
        Extension(
            "butterfly_mj.mujoco._native",
            ["butterfly_mj/mujoco/_native.c"],
            include_dirs=_mujoco_include(),
            # The results must equal the Python path's bit for bit: no fused multiply-adds, no
            # reassociation.
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        )
    ]
)
