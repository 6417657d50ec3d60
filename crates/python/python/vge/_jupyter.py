"""A Jupyter server extension, enabled when vge is installed
(etc/jupyter/jupyter_server_config.d/vge.json): the server's kernel websockets send each
message at once (TCP_NODELAY).

Without it, a message the server writes to the browser right after another waits for the
browser's acknowledgement of the first, which the browser delays by up to 40 ms (Nagle's
algorithm meeting delayed ACKs): every kernel reply (busy, the reply, idle) is such a burst.
Measured in JupyterLab 4 on localhost, a widget's message to the kernel and back took 48 ms
without this and 10 ms with it; for vge.show that is the difference between a mouse move
reaching the screen in about 200 ms and about 100 ms (docs/python.md). Nothing else changes:
the same bytes go out, in more, smaller packets.
"""

from __future__ import annotations

from typing import Any


def _jupyter_server_extension_points() -> "list[dict[str, str]]":
    return [{"module": "vge._jupyter"}]


def _load_jupyter_server_extension(serverapp: Any) -> None:
    try:
        from jupyter_server.services.kernels.websocket import KernelWebsocketHandler
    except ImportError:  # another server than jupyter_server 2
        serverapp.log.warning("vge: jupyter_server's KernelWebsocketHandler not found; kernel websockets keep Nagle's delay")
        return
    if getattr(KernelWebsocketHandler, "_vge_nodelay", False):
        return
    opened = KernelWebsocketHandler.open

    async def open_nodelay(self: Any, *args: Any, **kwargs: Any) -> Any:
        self.set_nodelay(True)
        return await opened(self, *args, **kwargs)  # type: ignore[no-untyped-call]

    KernelWebsocketHandler.open = open_nodelay  # type: ignore[method-assign]
    KernelWebsocketHandler._vge_nodelay = True  # type: ignore[attr-defined]
    serverapp.log.info("vge: kernel websockets send small messages at once (TCP_NODELAY)")
