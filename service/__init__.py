"""HTTP service of rolling-contacts: the planning core over FastAPI.

``service`` knows the planner and HTTP and holds no math: every request and
response model is the planner's (:mod:`planner.models`), so the CLI, Python
and HTTP entry points cannot drift. Build the app with
:func:`service.app.create_app`; run it with ``rolling-contacts serve``.
"""
