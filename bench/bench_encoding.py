"""Plan encodings on the paper's plan (8001 samples): size, encode and client-side decode.

Baseline: JSON (``dump_plan_json`` to encode, ``orjson.loads`` to decode, the
fastest JSON a Python client has), timed in the same process as the binary
forms. "columns" decodes to numpy arrays only (what a client that plots or
feeds a controller needs); "Plan" also validates into ``planner.models.Plan``.
Issue 13's goal: a Python client decodes the paper plan in under 20 ms.

    python -m bench.bench_encoding
"""

from __future__ import annotations

import orjson

import planner
from bench.bench_planner import _median_time
from planner.encoding import decode_arrow_columns, decode_npz_columns, decode_plan, encode_plan
from planner.paper import paper_request

DECODERS = {"json": orjson.loads, "npz": decode_npz_columns, "arrow": decode_arrow_columns}


def _median_s(fn, repeat: int = 7) -> float:
    return _median_time(fn, repeat)


def main() -> None:
    plan = planner.plan(paper_request())
    blobs = {fmt: encode_plan(plan, fmt) for fmt in DECODERS}
    rows = {}
    for fmt, blob in blobs.items():
        rows[fmt] = (
            len(blob),
            _median_s(lambda f=fmt: encode_plan(plan, f)),
            _median_s(lambda f=fmt, b=blob: DECODERS[f](b)),
            _median_s(lambda f=fmt, b=blob: decode_plan(b, f), repeat=3),
        )
    js = rows["json"]
    print(f"paper plan, {plan.t.shape[0]} samples; ratios are JSON / format (higher is better)")
    print(f"{'format':7s} {'bytes':>9s} {'B/sample':>9s} {'encode ms':>10s} {'decode ms':>10s}"
          f" {'x JSON':>7s} {'Plan ms':>8s}  goal: decode < 20 ms")
    for fmt, (size, enc, dec, full) in rows.items():
        ok = "ok" if dec < 0.020 else "MISSED"
        print(f"{fmt:7s} {size:9d} {size / plan.t.shape[0]:9.0f} {enc * 1e3:10.1f} {dec * 1e3:10.1f}"
              f" {js[2] / dec:7.1f} {full * 1e3:8.1f}  {ok if fmt != 'json' else ''}")


if __name__ == "__main__":
    main()
