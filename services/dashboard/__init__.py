"""The remote dashboard: a small ASGI server (Starlette + uvicorn) bridging the Zenoh bus to browsers over WebSocket.

Modules: ``config`` (listen address, loopback check), ``fanout`` (per-browser bounded queues, oldest dropped),
``state`` (what the bus says: services, subjects, recent poses), ``bridge`` (the Zenoh subscriptions and
queries), ``app`` (the HTTP and WebSocket routes), ``static/`` (the page, built assets committed). docs/dashboard.md.
"""
