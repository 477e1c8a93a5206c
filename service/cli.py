"""``rolling-contacts serve``: the subcommand this package adds to the project's CLI.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``serve = "service.cli:register"``. Options default to the settings
(``ROLLING_CONTACTS_HOST``, ``_PORT``, ``_WORKERS``); the limits come from the
environment as well (:mod:`service.settings`), which uvicorn's worker
processes inherit.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``serve`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "serve",
        help="run the HTTP service (uvicorn)",
        description="Serve /v1/plans, /v1/allocations, /v1/comparisons, /v1/backends, /healthz "
                    "and /readyz. Limits come from ROLLING_CONTACTS_* environment variables.",
    )
    p.add_argument("--host", help="interface to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="TCP port (default 8000; 0 picks a free one)")
    p.add_argument("--workers", type=int, help="worker processes (default 1)")
    p.add_argument("--log-level", default="info", help="uvicorn log level (default info)")
    p.set_defaults(func=cmd_serve)
    return p


def cmd_serve(args) -> int:
    import uvicorn

    from service.settings import Settings

    settings = Settings()
    host = args.host or settings.host
    port = settings.port if args.port is None else args.port
    workers = args.workers or settings.workers
    if workers > 1:  # workers re-import the app by name, each with its settings from the env
        uvicorn.run("service.app:app", host=host, port=port, workers=workers,
                    log_level=args.log_level)
    else:
        from service.app import create_app

        uvicorn.run(create_app(settings), host=host, port=port, log_level=args.log_level)
    return 0
