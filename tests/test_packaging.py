"""A quiet install: the wheel builds without warnings and ships the license notices and the bundled checkpoints."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_builds_quietly_with_licenses_and_checkpoints(tmp_path):
    import shutil

    src = tmp_path / "src"  # a copy, so the build leaves nothing in the working tree
    skip = shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "data", "results", "logs", "__pycache__")
    shutil.copytree(ROOT, src, ignore=skip)
    run = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-w", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "warning" not in (run.stdout + run.stderr).lower(), (run.stdout + run.stderr)[-3000:]
    (wheel,) = tmp_path.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.endswith("licenses/LICENSE") for n in names)
    bundled = [p.relative_to(ROOT).as_posix() for p in (ROOT / "checkpoints").rglob("model.safetensors")]
    assert bundled and all(b in names for b in bundled) and "checkpoints/config_schema.py" in names
    assert not any(n.startswith("tests/") for n in names)
    license_text = (ROOT / "LICENSE").read_text()
    assert "Columbia Artificial Intelligence and Robotics Lab" in license_text  # Diffusion Policy's MIT notice
    assert (ROOT / "CITATION.cff").read_text().startswith("cff-version:")


def test_the_repository_tracks_no_environment_and_no_link():
    """A clone gets sources, not a virtual environment or a symlink into someone's machine (one was committed once:
    a worktree's ``.venv`` link, which a checkout then put in place of the real environment)."""
    root = Path(__file__).resolve().parents[1]
    listed = subprocess.run(["git", "ls-files", "-s"], cwd=root, capture_output=True, text=True)
    if listed.returncode != 0:
        import pytest

        pytest.skip("not a git checkout")
    entries = [line.split(maxsplit=3) for line in listed.stdout.splitlines()]
    assert [e[3] for e in entries if e[0] == "120000"] == []  # mode 120000: a symbolic link
    assert [e[3] for e in entries if e[3].split("/")[0].startswith(".venv")] == []
