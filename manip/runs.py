"""Run folders: atomic writes, seeds, metadata. Figures and reports read only these files."""
from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from .errors import InputError


def default_run_dir(kind: str) -> Path:
    """runs/<kind>-<date>-<time> under the current folder."""
    return Path("runs") / f"{kind}-{time.strftime('%Y%m%d-%H%M%S')}"


def check_new_run_dir(path: Path) -> Path:
    """A run folder must not exist yet (or be empty): we never overwrite a run."""
    path = Path(path)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise InputError(f"--out {path}: already exists and is not empty; choose a new folder")
    return path


@contextlib.contextmanager
def staged_dir(final: Path):
    """Build a folder under a temporary name beside ``final`` and rename it into place only
    when the block succeeds, so ``final`` is either absent or complete."""
    final = check_new_run_dir(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
    os.chmod(tmp, 0o777 & ~_UMASK)
    try:
        yield tmp
        if final.exists():
            final.rmdir()  # empty, checked above
        os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


_UMASK = os.umask(0)
os.umask(_UMASK)


def _atomic(path: Path, write) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes files private; results are for sharing
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_json(path: Path, obj) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    _atomic(path, lambda f: f.write((json.dumps(obj, indent=2, default=_jsonable) + "\n").encode()))


def write_npz(path: Path, **arrays) -> None:
    """Write a .npz atomically."""
    _atomic(path, lambda f: np.savez(f, **arrays))


def read_json(path: Path):
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: not found (is this a run folder?)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def seed_sequences(seed: int, n: int) -> tuple[list[np.random.SeedSequence], dict]:
    """One child SeedSequence per batch member from the root ``seed``, and their record."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"--seed {seed!r}: expected an integer >= 0")
    children = np.random.SeedSequence(int(seed)).spawn(n)
    record = {"root_seed": int(seed), "numpy_bit_generator": "PCG64",
              "members": [{"member": i, "spawn_key": list(c.spawn_key)} for i, c in enumerate(children)]}
    return children, record


def metadata() -> dict:
    """Versions and the git commit of the code that made a run."""
    import mujoco

    from . import __version__

    commit = None
    with contextlib.suppress(Exception):
        repo = Path(__file__).resolve().parent.parent
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5).stdout.strip() or None
    return {"manip": __version__, "git_commit": commit, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "python": platform.python_version(), "machine": platform.machine(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


class StopRequest:
    """While active, SIGINT and SIGTERM set ``requested`` instead of killing the process, so a
    long run can write a checkpoint and a valid partial run folder before it exits."""

    def __init__(self):
        self.requested = None  # the signal number once one arrived

    def __enter__(self):
        import signal

        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handle(self, signum, frame):
        if self.requested is not None:  # a second signal: give up at once
            raise KeyboardInterrupt
        self.requested = signum

    def __exit__(self, *exc):
        import signal

        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def save_checkpoint(path: Path, obj: dict) -> None:
    """torch.save, atomically."""
    import torch

    _atomic(path, lambda f: torch.save(obj, f))


def load_checkpoint(path: Path) -> dict:
    import torch

    try:
        return torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{path}: no checkpoint here (is this a run folder?)") from None
    except Exception as exc:
        raise InputError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {exc})") from None


def progress(total: float, initial: float, desc: str, quiet: bool = False):
    """A progress bar over simulated seconds (stderr)."""
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="sim s", dynamic_ncols=True, mininterval=1.0,
                smoothing=0.1, disable=quiet)


def relative(path, base) -> str:
    """``path`` relative to the folder ``base`` (POSIX form), for what a run folder, a report or a
    reproduction records, so that it still holds when the folder is copied elsewhere."""
    return Path(os.path.relpath(Path(path).resolve(), Path(base).resolve())).as_posix()
