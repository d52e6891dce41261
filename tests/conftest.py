import contextlib
import importlib.util
import io
import subprocess
import warnings
from pathlib import Path

import pytest

from manip import cli as manip_cli


def run_cli(*args, cwd=None):
    """Run `manip ARGS` in this process, as `manip.cli.main` (what the `manip` command calls);
    return a CompletedProcess with its exit code, stdout and stderr. A process per call would
    cost its imports (about 2 s each, most of the suite's time); the tests that need a real
    process (signals, kills, locks held by another process, `python -m manip`) start their own."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        stack.enter_context(warnings.catch_warnings())
        warnings.simplefilter("ignore")
        try:
            code = manip_cli.main([str(a) for a in args])
        except SystemExit as exc:  # argparse: --help, or a usage error (exit 2)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["manip", *map(str, args)], code, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    return run_cli


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def example():
    """Load examples/NAME.py as a module: example("rls").RLS."""
    def load(name):
        spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    return load


# The order of the files (pyproject's addopts keep it: --no-loadscope-reorder). Under `-n auto
# --dist loadfile` a worker takes a file whole and queues the next one. From an empty numba cache
# scheme 2's first test file compiles its shared stages (est_step, about 2.5 min, then oe_epoch)
# holding manip.jit's lock while the other worker runs the scheme-1 files, which need no scheme-2
# kernel, so it does not wait on the lock; the reproduction's end-to-end test (3-4 min) follows
# rather than running alone at the end.
FIRST = ("test_scheme2_estimators.py", "test_runs_hardening.py", "test_scheme1_runs.py", "test_study_sweep.py",
         "test_study_report.py", "test_registry.py", "test_cli.py", "test_scheme2_kinematic.py")


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: FIRST.index(item.path.name) if item.path.name in FIRST else len(FIRST))
