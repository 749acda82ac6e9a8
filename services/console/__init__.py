"""The operator console: the cell in a browser (docs/console.md).

A library (:class:`~.model.ConsoleModel`, the console's picture of the cell fed by decoded bus
messages; :mod:`.controls`, what the page may ask; :class:`~.sessions.Sessions`, logins and
roles) and an adapter service (``service.py``) that moves messages between the bus and the
page's WebSocket, and serves the page (``static/``)."""
