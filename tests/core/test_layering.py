"""The core stays pure: importing every core module pulls in no web, database or cluster package."""

from __future__ import annotations

import subprocess
import sys

FORBIDDEN = ("fastapi", "starlette", "uvicorn", "sqlalchemy", "alembic", "httpx", "distributed", "regenlab_api")

PROGRAM = f"""
import pkgutil, importlib, sys
import regenlab_core
for info in pkgutil.walk_packages(regenlab_core.__path__, "regenlab_core."):
    importlib.import_module(info.name)
loaded = sorted(name for name in sys.modules if name.split(".")[0] in {FORBIDDEN!r})
print(",".join(loaded))
"""


def test_core_imports_no_web_packages() -> None:
    done = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == ""
