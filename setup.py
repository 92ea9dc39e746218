"""Build step of regen-mj: compile the native MuJoCo plugin library (regen_mj/plugin/*.c).

The library is a plain shared object (not a Python extension) that MuJoCo loads with
``mj_loadPluginLibrary``. It is compiled against the headers and ``libmujoco.so.<version>`` of the
mujoco package installed in the build environment (a build requirement pinned to the runtime
dependency's minor version in pyproject.toml), and that version is written beside it
(``MUJOCO_VERSION``) so that ``import regen_mj`` can refuse a mismatch with a clear message.
Everything else about the package is declared in pyproject.toml.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

# The plugin library: every C file of regen_mj/plugin (elemrd.c the damper, laws.c, sums.c, energy.c,
# road.c, tire.c, config.c, register.c), one shared object.
PLUGIN_SOURCES = sorted(str(p) for p in Path("regen_mj/plugin").glob("*.c"))
LIBRARY_NAME = "libregen_mj_plugin.so"


NO_COMPILER = (
    "regen-mj: building the native MuJoCo plugin (regen_mj/plugin/*.c) needs a C compiler, "
    "and none was found (tried $CC, cc, gcc, clang). Install one (Debian/Ubuntu: "
    "apt-get install gcc; macOS: xcode-select --install) and run pip install again."
)


class CompilerMissing(RuntimeError):
    pass


def _find_compiler() -> str:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name.split()[0]):
            return name
    raise CompilerMissing(NO_COMPILER)


def _mujoco() -> tuple[Path, str, Path]:
    """(package folder, version, libmujoco path) of the mujoco in this build environment."""
    import mujoco

    folder = Path(mujoco.__file__).resolve().parent
    version = mujoco.__version__
    candidates = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not candidates:
        raise RuntimeError(f"regen-mj: no libmujoco shared library in {folder} (mujoco {version})")
    exact = [c for c in candidates if c.name.endswith(version) or c.name == f"libmujoco.{version}.dylib"]
    return folder, version, (exact or candidates)[0]


def _write_bounds_header(folder: Path) -> None:
    """config_bounds.h from regen_mj/plugin/config_bounds.toml, through the same module the
    package checks its configs with (regen_mj/plugin/bounds.py, standard library only), so the
    plugin and Python refuse the same values with the same words."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("regen_mj_plugin_bounds", "regen_mj/plugin/bounds.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses looks the module up while building Bound
    spec.loader.exec_module(module)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config_bounds.h").write_text(module.c_header(module.load(Path("regen_mj/plugin/config_bounds.toml"))))


class BuildPyWithPlugin(build_py):
    """build_py, then compile the plugin library into the build tree next to the Python files."""

    def run(self) -> None:
        super().run()
        folder, version, library = _mujoco()
        compiler = _find_compiler()
        target = Path(self.build_lib) / "regen_mj" / "plugin"
        target.mkdir(parents=True, exist_ok=True)
        output = target / LIBRARY_NAME
        generated = Path(self.build_lib).parent / "regen_mj_include"  # config_bounds.h
        _write_bounds_header(generated)
        command = [
            *compiler.split(), "-O2", "-shared", "-fPIC", "-std=c11", "-D_GNU_SOURCE", "-Wall", "-Wextra",
            # Warnings fail the build in CI (.ci/run sets REGEN_MJ_WERROR=1), not on a user's
            # machine, where a newer compiler's new warning must not stop pip install.
            *(["-Werror"] if os.environ.get("REGEN_MJ_WERROR") == "1" else []),
            # The plugin must round like the numpy reference: no a*b+c contracted into one fma.
            "-ffp-contract=off", "-fno-fast-math",
            f'-DREGEN_MJ_MUJOCO_VERSION="{version}"',
            f"-I{folder / 'include'}", f"-I{generated}",
            *PLUGIN_SOURCES,
            "-o", str(output),
            str(library),
            # At run time libmujoco is already loaded by the mujoco module (same soname); the
            # rpath finds it beside us in a site-packages layout when loaded on its own.
            "-Wl,-rpath,$ORIGIN/../../mujoco",
            "-lm",
        ]
        self.announce("compiling the MuJoCo plugin: " + " ".join(command), level=2)
        try:
            subprocess.run(command, check=True)
        except FileNotFoundError:
            raise CompilerMissing(NO_COMPILER) from None
        except subprocess.CalledProcessError as exc:
            sys.exit(f"regen-mj: compiling the MuJoCo plugin failed (exit {exc.returncode}): {' '.join(command)}")
        (target / "MUJOCO_VERSION").write_text(version + "\n")


class BinaryDistribution(Distribution):
    """The wheel carries a compiled library: tag it for the platform, not py3-none-any."""

    def has_ext_modules(self) -> bool:
        return True


try:
    setup(cmdclass={"build_py": BuildPyWithPlugin}, distclass=BinaryDistribution)
except CompilerMissing as exc:
    sys.exit(str(exc))
