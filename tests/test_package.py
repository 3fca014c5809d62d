"""The package works installed from its wheel, outside the checkout: `replicate report` included."""

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from data_synth.generate import render_sequence

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_report_runs_from_an_installed_wheel(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                    "--wheel-dir", str(wheels), str(ROOT)], check=True, cwd=tmp_path)
    wheel = next(wheels.glob("replicate-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                    str(wheel)], check=True, cwd=tmp_path)
    # no network here: the dependencies come from this environment's site-packages, whose own .pth
    # files (this checkout's editable install among them) a plain path line does not run
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = subprocess.run([str(python), "-c", "import replicate; print(replicate.__file__)"], cwd=tmp_path,
                           env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(site), where                 # the wheel's copy, not the checkout's
    clip = tmp_path / "clip"
    render_sequence("no", clip, seed=1, n_frames=120, progress=False)
    r = subprocess.run([str(python), "-m", "replicate.cli", "report", str(clip / "video.mp4"), "--annotations",
                        str(clip / "annotations"), "--out", "report", "--seconds", "2", "--seeds", "2", "--quiet"],
                       cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Held out" in (tmp_path / "report" / "html" / "report.html").read_text()


def test_makes_commands_keep_compiled_modules_in_the_venv(tmp_path):
    """Where the machine sets PYTHONDONTWRITEBYTECODE, make's Python processes still write their
    compiled modules once, into .venv/pycache and nowhere else, instead of compiling every module
    again in every process."""
    probe = tmp_path / "probe.mk"
    probe.write_text("probe:\n\t@$(PY) -c 'import sys; print(sys.flags.dont_write_bytecode, sys.pycache_prefix)'\n")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    out = subprocess.run(["make", "--no-print-directory", "-s", "-f", "Makefile", "-f", str(probe), "probe"],
                         cwd=ROOT, env=env, capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0", str(ROOT / ".venv" / "pycache")]


@pytest.mark.parametrize("cached", [True, False])
def test_make_installs_the_pins_from_uvs_cache_first_and_from_pypi_when_it_lacks_them(tmp_path, cached):
    """The venv's set-up asks uv for the pins offline first (a warm cache: no revalidation, no
    rebuild of a source distribution) and online, with the same pins, only when that fails."""
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    log = tmp_path / "uv.log"
    (venv / "bin" / "python").write_text("#!/bin/sh\nexit 0\n")          # stands in for pip
    (venv / "bin" / "uv").write_text(f'#!/bin/sh\necho "$*" >> {log}\n'
                                     f'case "$*" in *--offline*) exit {0 if cached else 1};; esac\n')
    for f in ("python", "uv"):
        (venv / "bin" / f).chmod(0o755)
    r = subprocess.run(["make", "--no-print-directory", "-s", f"VENV={venv}", str(venv / ".stamp")],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    calls = log.read_text().splitlines()
    pins = "-r requirements.txt -r requirements-dlib.txt"
    assert calls[0].endswith(f"--offline {pins}")
    assert calls[1:-1] == ([] if cached else [calls[0].replace("--offline ", "")])
    assert calls[-1].endswith("--no-deps --no-build-isolation -e .")
    assert ("not in uv's cache" in r.stdout) is not cached
    assert (venv / ".stamp").is_file()
