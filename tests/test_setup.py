"""Set-up from the project's own files: idempotent, and a clear message when the stack is missing."""
import os
import subprocess


from conftest import ROOT


def bash(script, env=None, timeout=120):
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout, env=env or dict(os.environ), stdin=subprocess.DEVNULL)


def test_second_setup_installs_nothing():
    r = bash("source tools/setup_env.sh && echo PY=$PARSPH_PY && echo PETSC_DIR=$PETSC_DIR")
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", f"a second set-up did work: {r.stderr}"
    assert "PY=" in r.stdout and "petsc" in r.stdout


def test_missing_packages_without_root_give_one_message(tmp_path):
    # stand-ins: dpkg-query reports nothing installed, id says we are not root
    (tmp_path / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")
    (tmp_path / "id").write_text("#!/bin/sh\necho 1000\n")
    for f in ("dpkg-query", "id"):
        os.chmod(tmp_path / f, 0o755)
    env = dict(os.environ, PATH=f"{tmp_path}:{os.environ['PATH']}")
    env.pop("PARSPH_PYTHON", None)
    r = bash("source tools/setup_env.sh", env=env)
    assert r.returncode == 3
    assert "apt-get install" in r.stderr and "python3-petsc4py" in r.stderr and "conda-forge" in r.stderr
    assert "Traceback" not in r.stderr


def test_python_without_stack_gets_install_message(tmp_path):
    # a bare venv without system site packages has none of the stack
    venv = tmp_path / "bare"
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--without-pip", str(venv)], check=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([str(venv / "bin" / "python"), "-m", "parsph", "taylor_green"], capture_output=True,
                       text=True, env=env, timeout=60)
    assert r.returncode == 3, r.stderr
    assert "import numpy failed" in r.stderr and "apt-get install" in r.stderr and "conda-forge" in r.stderr
    assert "Traceback" not in r.stderr
