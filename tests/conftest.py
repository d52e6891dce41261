import os
import subprocess
import sys

import pytest


def run_cli(*args, cwd=None, timeout=600):
    """Run `python -m manip ARGS` in a subprocess; return the CompletedProcess."""
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([sys.executable, "-m", "manip", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli
