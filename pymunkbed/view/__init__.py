"""``pymunkbed view``: a scene live in the browser, rebuilt as its file is saved.

From Python (a notebook, say)::

    from pymunkbed.view import LiveRun, serve, shutdown
    server, _ = serve(LiveRun("my_scene.toml"))
    print(server.url)          # open it; the scene runs until
    shutdown(server)

:mod:`~pymunkbed.view.live` steps the scene; :mod:`~pymunkbed.view.server` serves
the page (``static/``) and the frames on 127.0.0.1 only.
"""

from .live import LiveRun
from .server import ViewServer, serve, shutdown

__all__ = ["LiveRun", "ViewServer", "serve", "shutdown"]
