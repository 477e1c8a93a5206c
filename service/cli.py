"""``rolling-contacts serve``: the subcommand this package adds to the project's CLI.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``serve = "service.cli:register"``. Options default to the settings
(``ROLLING_CONTACTS_HOST``, ``_PORT``, ``_WORKERS``); the limits come from the
environment as well (:mod:`service.settings`), which uvicorn's worker
processes inherit. The connection layer (header and body timeouts, header
size limit, connection cap, keep-alive, graceful shutdown) is set from the
same settings (:func:`service.protocol.uvicorn_options`). On SIGTERM or
SIGINT the server stops accepting, lets requests in flight finish for up to
``ROLLING_CONTACTS_SHUTDOWN_TIMEOUT_S``, kills the solver processes and exits 0.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading

import uvicorn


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
    """Run uvicorn until SIGTERM/SIGINT; 0 after a graceful shutdown."""
    from uvicorn.supervisors import Multiprocess

    from service.protocol import uvicorn_options
    from service.settings import env_settings

    settings = env_settings()
    host = args.host or settings.host
    port = settings.port if args.port is None else args.port
    workers = args.workers or settings.workers
    options = uvicorn_options(settings, args.log_level)
    if workers > 1:  # workers re-import the app by name, each with its settings from the env
        config = uvicorn.Config("service.app:app", host=host, port=port, workers=workers,
                                **options)
        sock = config.bind_socket()
        Multiprocess(config, sockets=[sock]).run()  # exits 0 after SIGTERM
    else:
        from service.app import create_app

        config = uvicorn.Config(create_app(settings), host=host, port=port, **options)
        GracefulServer(config).run()
    return 0


class GracefulServer(uvicorn.Server):
    """uvicorn's server, but a SIGTERM/SIGINT that it handled is not re-raised at the end.

    uvicorn re-raises the captured signal after its graceful shutdown, so the process
    would end "killed by SIGTERM" (status 143) although it shut down cleanly.
    """

    @contextlib.contextmanager
    def capture_signals(self):
        """Handle SIGINT/SIGTERM as uvicorn does, without re-raising them afterwards."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        old = {sig: signal.signal(sig, self.handle_exit)
               for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
