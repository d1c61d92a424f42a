"""The demo data the run command loads: its numbers equal `regenlab analyze` on the same files."""

from __future__ import annotations

import json
import subprocess
import sys

from fastapi.testclient import TestClient

from regenlab_api.admin import DEMO_EMAIL, DEMO_PASSWORD, seed_demo
from regenlab_api.config import Settings
from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.services import Services


def test_demo_trials_equal_the_cli_analysis_of_their_files(settings: Settings, client: TestClient,
                                                           services: Services) -> None:
    seed = seed_demo(settings)
    assert seed_demo(settings).trial_ids == seed.trial_ids  # idempotent: a second start adds nothing
    for job_id in seed.job_ids:  # each queued job through the worker's code and the service's storing
        claimed = store.claim(services.session_factory, job_id, "demo-test", lease_s=60.0)
        assert claimed is not None
        assert run_in_process(services.session_factory, claimed, settings) == "succeeded"
    token = client.post("/api/auth/token", data={"username": DEMO_EMAIL, "password": DEMO_PASSWORD}).json()
    headers = {"Authorization": f"Bearer {token['access_token']}"}
    listed = {trial["id"]: trial for trial in client.get("/api/trials", headers=headers).json()}
    assert set(seed.trial_ids) <= set(listed)
    for trial_id, log_path in zip(seed.trial_ids, seed.log_paths, strict=True):
        served = client.get(f"/api/trials/{trial_id}/strides", headers=headers).json()["strides"]
        done = subprocess.run([sys.executable, "-m", "regenlab_api.cli", "analyze", str(log_path), "--json"],
                              capture_output=True, text=True, check=True, timeout=300)
        assert served == json.loads(done.stdout)["strides"]
        assert listed[trial_id]["n_strides"] == len(served) > 0
