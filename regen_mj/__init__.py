"""regen-mj: vehicle suspensions with an ELEMRD (energy-regenerative MR damper) in MuJoCo.

Reproduces and extends Wei et al., World Electric Vehicle Journal 2025, 16(8), 455.

``import regen_mj`` registers the native MuJoCo plugins (`plugin_library`); the other names
load on first use (PEP 562), so that the ``regen-mj`` command and the helper processes start
fast and a bad option fails before numpy, scipy and the engines are imported.
"""

import sys
from importlib import import_module
from typing import Any

try:
    # The native ELEMRD and tire plugins, registered with MuJoCo before any model is compiled (the
    # MJCF files declare them). This is the one MuJoCo import at package import; the guard covers
    # the whole of it (a Ctrl-C under load lands in the mujoco import itself).
    from .plugin import load as _load_plugin
    from .plugin import plugin_library as plugin_library

    _load_plugin()
except (KeyboardInterrupt, ImportError) as _exc:
    # Ctrl-C in the command's start-up: one line. Inside MuJoCo's own import it comes back as
    # ImportError("initialization failed") with the KeyboardInterrupt as its context.
    _cause: BaseException | None = _exc
    while _cause is not None and not isinstance(_cause, KeyboardInterrupt):
        _cause = _cause.__cause__ or _cause.__context__
    if _cause is not None and sys.argv and sys.argv[0].endswith(("regen-mj", "regen_mj/cli.py", "-m")):
        print("regen-mj: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    raise

_EXPORTS = {
    "Elemrd": ".elemrd",
    "ElemrdParams": ".params",
    "ParameterError": ".params",
    "QuarterCarParams": ".params",
    "RoadSpec": ".road",
    "Rollout": ".rollout",
    "RunConfig": ".rollout",
    "VehicleParams": ".params",
    "build_quarter_car": ".model",
    "load_vehicle": ".params",
    "run": ".engine",
    "run_batch": ".engine",
    "run_full_car": ".engine",
    "run_full_car_batch": ".engine",
}

__all__ = sorted([*_EXPORTS, "plugin_library"])
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'regen_mj' has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
