"""Shared fixtures: the real calibration files beside the repository (../shared, as the Rust
tests read them) and a tiny synthetic dataset rendered by the egomocap binary."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def calibration_dir() -> Path:
    d = SHARED / "calibration"
    if not (d / "fisheye.calibration_01_12.json").exists():
        pytest.fail(f"{d}: the real calibration files are missing (the shared/ folder beside the repository)")
    return d


def _binary() -> Path | None:
    """The egomocap binary: $EGOMOCAP_BIN, else the one `cargo test` / `cargo build` left."""
    if os.environ.get("EGOMOCAP_BIN"):
        return Path(os.environ["EGOMOCAP_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("debug", "release"):
        if (target / profile / "egomocap").exists():
            return target / profile / "egomocap"
    return None


@pytest.fixture(scope="session")
def egomocap_binary() -> Path:
    """The egomocap binary; without one the tests that need it skip, except where .ci/run sets
    EGOMOCAP_REQUIRE_BINARY: there they must run."""
    binary = _binary()
    if binary is None:
        why = "no egomocap binary (set EGOMOCAP_BIN or build it)"
        if os.environ.get("EGOMOCAP_REQUIRE_BINARY"):
            pytest.fail(why)
        pytest.skip(why)
    return binary


@pytest.fixture(scope="session")
def jog_dataset(egomocap_binary, tmp_path_factory) -> Path:
    """Twelve 256² frames of DeepMimic's jog with their labels (`egomocap synth`): frames the
    body network has not seen, with true joints from the renderer."""
    jog = SHARED / "mocap" / "deepmimic" / "humanoid3d_jog.txt"
    if not jog.exists():
        pytest.fail(f"{jog} is missing (the shared/ folder beside the repository)")
    out = tmp_path_factory.mktemp("data") / "jog"
    args = [str(egomocap_binary), "synth", "--out", str(out), "--sequences", "1", "--frames", "12",
            "--seed", "5", "--samples", "1", "--procedural", "0", "--motions", str(jog)]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(f"{' '.join(args)} failed:\n{done.stderr}")
    return out


@pytest.fixture
def frames_dir(jog_dataset, tmp_path) -> Path:
    """The jog frames alone in a folder, as a user's footage would be."""
    d = tmp_path / "frames"
    shutil.copytree(jog_dataset / "seq_00000" / "images", d)
    return d
