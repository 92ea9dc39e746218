"""meshcat's zmq/websocket bridge bound to 127.0.0.1 only: ``python -m regen_mj.viz.server``.

meshcat 0.3.2 binds its zmq socket to 127.0.0.1 but its web server with tornado's
``Application.listen(port)``, which listens on every interface. This subclass forces the address,
so the scene is never reachable from another machine. It prints ``zmq_url=...`` and
``web_url=...`` lines like meshcat's own server, then serves until terminated.
"""

from __future__ import annotations

import sys

LOOPBACK = "127.0.0.1"


def _bridge_class():
    from .viewer import _meshcat

    _meshcat()  # imports meshcat without its import-time DeprecationWarning
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_loopback(port, address=None, **kwargs):  # noqa: ARG001 - address is forced
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = listen_loopback
            return app

    return LoopbackBridge


def main() -> int:
    bridge = _bridge_class()(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
