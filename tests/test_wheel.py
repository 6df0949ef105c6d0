"""The built wheel carries everything a user needs and no generic top-level import names."""

import json
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GENERIC_NAMES = ("hw", "train", "assets", "models", "bench")
SKIP_WHILE_COPYING = shutil.ignore_patterns(
    ".git", "build", "dist", "*.egg-info", "__pycache__", "node_modules", ".pytest_cache", ".venv"
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the checkout (so the checkout gets no build/ folder)."""
    work = tmp_path_factory.mktemp("wheel")
    source = work / "source"
    shutil.copytree(ROOT, source, ignore=SKIP_WHILE_COPYING)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(work / "dist"), str(source)],
        check=True,
        cwd=work,
    )  # fmt: skip
    (built,) = (work / "dist").glob("jenkins_env-*.whl")
    return built


def test_wheel_holds_the_package_assets_and_models_only(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top_level = {name.split("/")[0] for name in names}
    assert {t for t in top_level if not t.endswith(".dist-info")} == {"jenkins_env"}
    for name in ("follower.xml", "leader.xml", "scene.xml", "README.md", "LICENSE"):
        assert f"jenkins_env/assets/koch_v1_1/{name}" in names, name
    for card in ROOT.glob("models/*/card.json"):
        assert f"jenkins_env/models/{card.parent.name}/card.json" in names, card


def test_installed_wheel_imports_and_loads_an_arm(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q",
         str(wheel)],
        check=True,
        cwd=tmp_path,
    )  # fmt: skip
    script = (
        "import importlib.util, json, sysconfig, jenkins_env\n"
        "from jenkins_env.resources import asset_path\n"
        "from jenkins_env.sim import MujocoArm\n"
        "arm = MujocoArm.standalone('follower')\n"
        "arm.tick()\n"
        "site = sysconfig.get_paths()['purelib']\n"
        f"generic = [n for n in {GENERIC_NAMES!r} if importlib.util.find_spec(n)]\n"
        "print(json.dumps({'package': jenkins_env.__file__, 'scene': str(asset_path()),\n"
        "  'site': site, 'generic': generic, 'ee': arm.ee_position().tolist()}))\n"
    )
    run = subprocess.run(
        [str(python), "-c", script],
        check=True,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"},
    )
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(report["package"]).is_relative_to(env_dir), report
    assert Path(report["scene"]).is_relative_to(env_dir), report
    assert report["generic"] == [], report
    assert not any((Path(report["site"]) / name).exists() for name in GENERIC_NAMES)
    assert len(report["ee"]) == 3
