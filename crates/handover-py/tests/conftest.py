import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def cli():
    """The `handover` binary (HANDOVER_BIN, else the repository's release build)."""
    path = os.environ.get("HANDOVER_BIN") or str(ROOT / "target" / "release" / "handover")
    if not os.path.exists(path):
        path = shutil.which("handover")
    assert path and os.path.exists(path), "build the tool first: cargo build --release"
    return path


@pytest.fixture(scope="session")
def cli_run(cli, tmp_path_factory):
    """Runs `handover run --preset P --no-plots --no-report` once per preset; returns its dir."""
    done = {}

    def run(preset):
        if preset not in done:
            out = tmp_path_factory.mktemp(preset)
            subprocess.run([cli, "run", "--preset", preset, "--no-plots", "--no-report",
                            "--out", str(out)], check=True, capture_output=True)
            done[preset] = out
        return done[preset]

    return run
