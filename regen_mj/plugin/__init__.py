"""The native MuJoCo plugin library (ELEMRD actuator ``regen_mj.elemrd``, tire ``regen_mj.tire``).

The C sources sit in this folder; ``pip install .`` compiles them against the installed mujoco
(setup.py) and writes the mujoco version it built against into ``MUJOCO_VERSION``. `load` (called
by ``import regen_mj``) checks that version against the running mujoco and registers the plugins
with ``mujoco.mj_loadPluginLibrary`` once per process.
"""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco

from ..errors import ServiceError

LIBRARY_NAME = "libregen_mj_plugin.so"
ELEMRD_PLUGIN = "regen_mj.elemrd"
TIRE_PLUGIN = "regen_mj.tire"

_loaded: str | None = None


def _installed_library() -> Path | None:
    """The library of the installed regen-mj distribution (for code imported from a source
    checkout, which holds only the C sources), or None."""
    from importlib import metadata

    for dist in metadata.distributions(name="regen-mj"):  # a checkout's own egg-info comes first
        path = Path(str(dist.locate_file(f"regen_mj/plugin/{LIBRARY_NAME}")))
        if path.is_file():
            return path
    return None


def plugin_library() -> str:
    """Path of the compiled plugin library: beside this file, else the installed distribution's;
    ServiceError if there is none."""
    path = Path(__file__).resolve().parent / LIBRARY_NAME
    if not path.is_file():
        path = _installed_library() or path
    if not path.is_file():
        raise ServiceError(
            f"the regen-mj MuJoCo plugin library {str(path)!r} is missing: install the package with "
            "pip install . (it compiles regen_mj/plugin/*.c), not from a source tree on sys.path")
    return str(path)


def built_against() -> str:
    """The mujoco version the library was compiled against."""
    return (Path(plugin_library()).parent / "MUJOCO_VERSION").read_text().strip()


def load() -> str:
    """Register the plugins with MuJoCo (once); returns the library path.

    Raises ServiceError if the library is missing or was built for another mujoco version.
    """
    global _loaded
    if _loaded is not None:
        return _loaded
    path = plugin_library()
    built = built_against()
    if built != mujoco.__version__:
        raise ServiceError(
            f"the regen-mj MuJoCo plugin was built against mujoco {built} but mujoco "
            f"{mujoco.__version__} is installed: reinstall regen-mj (pip install --force-reinstall .) "
            "so the plugin is compiled for this mujoco")
    mujoco.mj_loadPluginLibrary(path)
    _loaded = path
    return path


@functools.cache
def layout() -> dict[str, int]:
    """The ELEMRD plugin's state layout as the compiled library defines it (register.c's table
    ``kLayout``, the enums of layout.h): each name (``S_COIL``, ``NSTATE``, ``E_STORE``, ...) -> its offset or size.
    Every offset the Python side uses is read from here, so none is typed twice."""
    import ctypes

    lib = ctypes.CDLL(plugin_library())
    lib.regen_mj_plugin_layout_name.restype = ctypes.c_char_p
    lib.regen_mj_plugin_layout_name.argtypes = [ctypes.c_int]
    lib.regen_mj_plugin_layout_value.argtypes = [ctypes.c_int]
    entries = {lib.regen_mj_plugin_layout_name(i).decode(): int(lib.regen_mj_plugin_layout_value(i))
               for i in range(lib.regen_mj_plugin_layout_size())}
    lib.regen_mj_plugin_law_name.restype = ctypes.c_char_p
    lib.regen_mj_plugin_law_name.argtypes = [ctypes.c_int]
    _laws.extend(lib.regen_mj_plugin_law_name(i).decode() for i in range(entries["NLAW"]))
    return entries


_laws: list[str] = []


def law_names() -> tuple[str, ...]:
    """The plugin's laws (its config ``law``), in laws.c's order: "current" (ctrl is the coil
    current) first, then the shipped laws."""
    layout()
    return tuple(_laws)
