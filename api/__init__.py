"""gaitwatch.api: the local REST API (INTERFACES.md section 6), JSON only.

- `gaitwatch.api.app`: ``create_app(*, database, token, health, tz=None, ...) -> FastAPI``.
- `gaitwatch.api.server`: ``ApiServer(app, host, port, *, allow_remote=False)``, ``start()``,
  ``stop()``, ``.port``, ``.url`` (uvicorn in a background thread).
- `gaitwatch.api.token`: ``load_or_create_token(path) -> str`` (a 0600 file).
"""
