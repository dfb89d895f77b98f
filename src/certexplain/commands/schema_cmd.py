"""`certexplain schema`: the JSON Schema of the envelope spec format (for editors, CI)."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema (draft 2020-12) of the spec format")
    p.add_argument("--json", action="store_true", help="(the output is JSON either way)")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..schema import spec_schema
    print(json.dumps(spec_schema(), indent=2))
    return 0
