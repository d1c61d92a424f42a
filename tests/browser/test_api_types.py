"""The checked-in TypeScript API types and field metadata are generated from the current
OpenAPI document, by the very commands of `npm run gen:api`.

Regenerate with `cd frontend && npm run gen:api` after changing a route or schema.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FRONTEND = ROOT / "frontend"
GENERATED = {"src/api/schema.d.ts": "schema.d.ts", "src/api/fields.ts": "fields.ts"}
DOCUMENT = "node_modules/.cache/openapi.json"


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory: pytest.TempPathFactory, frontend_dist: Path) -> Path:
    """`npm run gen:api` with its outputs redirected to a temporary directory."""
    out = tmp_path_factory.mktemp("gen-api")
    script = json.loads((FRONTEND / "package.json").read_text(encoding="utf-8"))["scripts"]["gen:api"]
    for path, name in {DOCUMENT: "openapi.json", **GENERATED}.items():
        script = script.replace(path, shlex.quote(str(out / name)))
    env = {**os.environ, "PATH": f"{FRONTEND / 'node_modules' / '.bin'}{os.pathsep}{os.environ['PATH']}"}
    subprocess.run(["bash", "-euo", "pipefail", "-c", script], check=True, capture_output=True, cwd=FRONTEND, env=env,
                   timeout=240)
    return out


@pytest.mark.parametrize("checked_in", list(GENERATED))
def test_schema_types_are_up_to_date(regenerated: Path, checked_in: str) -> None:
    path = FRONTEND / checked_in
    assert path.is_file(), f"frontend/{checked_in} is missing: run `npm run gen:api` in frontend/"
    assert (regenerated / GENERATED[checked_in]).read_text(encoding="utf-8") == path.read_text(encoding="utf-8"), (
        f"frontend/{checked_in} is stale: run `npm run gen:api` in frontend/")
