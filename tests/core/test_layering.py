"""The layers stay apart: importing every module of the core pulls in no web, database or
cluster package, and every module of the worker package none of the web or database ones."""

from __future__ import annotations

import subprocess
import sys

import pytest

WEB_AND_DATABASE = ("fastapi", "starlette", "uvicorn", "sqlalchemy", "alembic", "psycopg", "httpx", "argon2",
                    "regenlab_api")
FORBIDDEN = {"regenlab_core": (*WEB_AND_DATABASE, "distributed", "regenlab_worker"),
             "regenlab_worker": WEB_AND_DATABASE,
             "regenlab_schema": (*WEB_AND_DATABASE, "distributed", "regenlab_worker", "regenlab_core")}

PROGRAM = """
import pkgutil, importlib, sys
package = importlib.import_module({package!r})
for info in pkgutil.walk_packages(package.__path__, {package!r} + "."):
    importlib.import_module(info.name)
loaded = sorted(name for name in sys.modules if name.split(".")[0] in {forbidden!r})
print(",".join(loaded))
"""


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(package: str) -> None:
    program = PROGRAM.format(package=package, forbidden=FORBIDDEN[package])
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == "", f"{package} imports {done.stdout.strip()}"
