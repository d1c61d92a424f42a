"""The checked-in TypeScript API types are generated from the current OpenAPI document.

Regenerate with `cd frontend && npm run gen:api` after changing a route or schema.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHECKED_IN = ROOT / "frontend" / "src" / "api" / "schema.d.ts"
GENERATOR = ROOT / "frontend" / "node_modules" / ".bin" / "openapi-typescript"


def test_schema_types_are_up_to_date(tmp_path: Path, frontend_dist: Path) -> None:
    document = tmp_path / "openapi.json"
    generated = tmp_path / "schema.d.ts"
    subprocess.run([str(ROOT / "scripts" / "dump-openapi"), str(document)], check=True, timeout=120)
    subprocess.run([str(GENERATOR), str(document), "-o", str(generated)], check=True, capture_output=True,
                   cwd=ROOT / "frontend", timeout=120)
    assert CHECKED_IN.is_file(), "frontend/src/api/schema.d.ts is missing: run `npm run gen:api` in frontend/"
    assert generated.read_text(encoding="utf-8") == CHECKED_IN.read_text(encoding="utf-8"), (
        "frontend/src/api/schema.d.ts is stale: run `npm run gen:api` in frontend/")
