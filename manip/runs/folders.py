"""Run folders: atomic writes, locks, checkpoints, seeds, metadata, and the checked reading of\nwhat a run folder holds. Figures and reports read only these files."""
from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import importlib.metadata
import json
import os
import platform
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ..errors import InputError


def default_run_dir(kind: str) -> Path:
    """runs/<kind>-<date>-<time> under the current folder."""
    return Path("runs") / f"{kind}-{time.strftime('%Y%m%d-%H%M%S')}"


def check_new_run_dir(path: Path) -> Path:
    """A run folder must not exist yet (or be empty but for a lock file), and its nearest existing
    parent must be a folder we may write in: we never overwrite a run, and check before creating
    anything."""
    path = Path(path)
    try:
        if path.exists() and (not path.is_dir() or any(p.name != LOCK_NAME for p in path.iterdir())):
            raise InputError(f"--out {path}: already exists and is not empty; choose a new folder")
        parent = path.parent
        while not parent.exists():
            parent = parent.parent
    except OSError as exc:
        raise InputError(f"--out {path}: cannot be used ({_reason(exc)})") from None
    if not parent.is_dir():
        raise InputError(f"--out {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"--out {path}: cannot write in {parent} (permission denied)")
    return path


def _reason(exc: OSError) -> str:
    """An OSError in a few words: "No space left on device", "Read-only file system"..."""
    return exc.strerror or type(exc).__name__


def _mkdir(path: Path) -> None:
    """mkdir -p, with an unusable place turned into one line (read-only, no space...)."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot create the folder ({_reason(exc)})") from None


def new_run_dir(path: Path) -> Path:
    """Create the (checked) run folder ``path``."""
    _mkdir(check_new_run_dir(path))
    return Path(path)


@contextlib.contextmanager
def staged_dir(final: Path):
    """Build a folder under a temporary name beside ``final`` and rename it into place only
    when the block succeeds, so ``final`` is either absent or complete."""
    final = check_new_run_dir(final)
    _mkdir(final.parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
        os.chmod(tmp, 0o777 & ~_UMASK)
    except OSError as exc:
        raise InputError(f"{final}: cannot create the folder ({_reason(exc)})") from None
    try:
        yield tmp
        try:
            if final.exists():
                final.rmdir()  # empty, checked above
            os.rename(tmp, final)
        except OSError as exc:  # another process made it meanwhile
            raise InputError(f"--out {final}: appeared while this one was written ({_reason(exc)}); "
                             "choose a new folder") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


_UMASK = os.umask(0)
os.umask(_UMASK)


TEMP_SUFFIX = ".partial"  # every temporary file of _atomic ends so (see remove_partial_files)
_writes = [0, 0]  # (pid, atomic writes begun by that process): the test hook counts per process


def _test_kill(stage: str) -> None:
    """Test hook: with MANIP_TEST_KILL_AT="write:N" the process SIGKILLs itself at the N-th atomic
    write once the temporary file is complete, before the rename; with "after:N" just after the
    N-th rename. Between writes (an epoch, the final figures) the folder is as at "after:N"."""
    spec = os.environ.get("MANIP_TEST_KILL_AT")
    if spec and spec == f"{stage}:{_writes[1]}":
        os.kill(os.getpid(), signal.SIGKILL)


def _atomic(path: Path, write) -> None:
    """Write ``path`` through a temporary file beside it and a rename, so a reader (or a process
    killed at any moment) sees the old file or the new one, never a part. An unusable folder
    (missing, read-only, full) becomes one InputError line; the temporary file is removed."""
    path = Path(path)
    if _writes[0] != os.getpid():
        _writes[:] = [os.getpid(), 0]
    _writes[1] += 1
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({_reason(exc)})") from None
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes files private; results are for sharing
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        _test_kill("write")
        os.replace(tmp, path)
        _test_kill("after")
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise InputError(f"{path}: cannot write ({_reason(exc)}); the previous version, if any, is kept") from None
        raise


def remove_partial_files(folder: Path) -> None:
    """Remove what writers killed mid-write left in ``folder``: _atomic's temporary files
    (.NAME.XXXX.partial), figures' (.NAME.tmp.png) and staged folders (.NAME.partial-XXXX). Only
    call it while holding the folder's lock."""
    for p in Path(folder).glob(".*"):
        if p.is_file() and (p.name.endswith(TEMP_SUFFIX) or p.name.endswith(".tmp.png")):
            p.unlink()
        elif p.is_dir() and ".partial-" in p.name:
            shutil.rmtree(p, ignore_errors=True)


LOCK_NAME = ".lock"


@contextlib.contextmanager
def lock(folder: Path):
    """Hold the folder's writer lock (flock on FOLDER/.lock) for the block, or refuse with one
    line if another live process holds it. The OS drops the lock when its holder exits in any
    way, SIGKILL included, so a stale lock file never blocks anyone."""
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_UMASK)
    except OSError as exc:
        raise InputError(f"{folder}: cannot lock the folder ({_reason(exc)})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise InputError(f"{folder}: cannot lock the folder ({_reason(exc)})") from None
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise InputError(f"{folder}: another process (pid {holder}) is writing this folder; wait for it "
                             "to end or choose another folder") from None
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the flock


def write_json(path: Path, obj) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    _atomic(path, lambda f: f.write((json.dumps(obj, indent=2, default=_jsonable) + "\n").encode()))


def write_npz(path: Path, **arrays) -> None:
    """Write a .npz atomically."""
    _atomic(path, lambda f: np.savez(f, **arrays))


def read_json(path: Path, expect: type | None = dict):
    """A JSON file of a run folder; ``expect``: the type its top level must have."""
    path = Path(path)
    try:
        obj = json.loads(path.read_bytes())
    except FileNotFoundError:
        raise InputError(f"{path}: not found (is this a run folder?)") from None
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({_reason(exc)})") from None
    if expect is not None and not isinstance(obj, expect):
        raise InputError(f"{path}: expected a JSON {_JSON_NAMES.get(expect, expect.__name__)}, "
                         f"got {_JSON_NAMES.get(type(obj), type(obj).__name__)}")
    return obj


_JSON_NAMES = {dict: "object", list: "array", str: "string", int: "number", float: "number", bool: "boolean",
               type(None): "null"}


NUM = (int, float)
OPT_NUM = (int, float, type(None))


def check_shape(path: Path, value, shape, where: str = ""):
    """``value`` (read from ``path``) has ``shape``: a type or tuple of types (bool is never a
    number), a dict {key: shape} of required keys ("key?" optional), or a one-item list [shape]
    for a list whose items have that shape. Returns ``value``; else one line naming the place."""
    if isinstance(shape, dict):
        if not isinstance(value, dict):
            raise InputError(f"{path}: {where or 'the file'} is not a JSON object (is this the right kind of file?)")
        for key, sub in shape.items():
            name, optional = key.rstrip("?"), key.endswith("?")
            if name in value:
                check_shape(path, value[name], sub, f"{where}.{name}" if where else name)
            elif not optional:
                raise InputError(f"{path}: no {where + '.' if where else ''}{name} (is this the right kind of file?)")
    elif isinstance(shape, list):
        if not isinstance(value, list):
            raise InputError(f"{path}: {where} is not a list")
        for i, v in enumerate(value):
            check_shape(path, v, shape[0], f"{where}[{i}]")
    else:
        types = shape if isinstance(shape, tuple) else (shape,)
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            want = " or ".join(_JSON_NAMES.get(t, t.__name__) for t in types)
            raise InputError(f"{path}: {where} is {str(value)[:40]!r}, expected a {want}")
    return value


_PAYLOAD = {"M": NUM, "B": NUM, "K": NUM}
# What the readers of summary.json (eval, report, render, plot, figures) use, per scheme.
SUMMARY = {"experiment": str, "status": str, "root_seed": int, "sim_seconds": NUM, "wall_seconds": NUM,
           "objects": dict, "per_seed": [{"seed": int, "status": str}]}
SUMMARY_SCHEME1 = {**SUMMARY, "test_seconds": NUM, "evaluated_on?": str, "per_seed": [{
    "seed": int, "status": str, "expert_weights": [[NUM]], "gating_mean": dict, "ufb_ms_start": NUM,
    "ufb_ms_end": OPT_NUM, "assessment?": {"expert_of": dict, "rel_err": dict, "nearest_expert": dict,
                                           "goes_to_nearest": bool, "success": bool, "reasons": [str]}}]}
_TEST = {"object": str, "trained": bool, "in_range": bool, "true": _PAYLOAD, "estimated": dict, "rel_err": dict,
         "error_vs_time": dict, "recognition_time": OPT_NUM, "rmse_learned": OPT_NUM, "rmse_feedback_only": OPT_NUM,
         "estimated_rescaled?": dict}
SUMMARY_SCHEME2 = {**SUMMARY, "model": str, "estimate": str, "psi": str, "estimator": str, "sensor_noise": str,
                   "noise_std": [NUM], "test_hold": NUM, "test_holds": int, "train_ranges": dict,
                   "per_seed": [{"seed": int, "status": str, "test": [_TEST], "psi_fit?": dict}]}


def read_summary(run: Path) -> dict:
    """summary.json of a run folder (train or eval), checked for what its readers use."""
    path = Path(run) / "summary.json"
    s = read_json(path)
    check_shape(path, s, SUMMARY)
    s = check_shape(path, s, SUMMARY_SCHEME2 if "estimator" in s else SUMMARY_SCHEME1)
    for name, o in s["objects"].items():
        check_shape(path, o, _PAYLOAD, f"objects.{name}")
    return s


def read_seeds(run: Path) -> dict:
    """seeds.json of a trained run folder, checked."""
    path = Path(run) / "seeds.json"
    return check_shape(path, read_json(path), {"root_seed": int, "members": [{"member": int, "spawn_key": [int]}]})


def read_config(run: Path) -> dict:
    """config.json of a run folder (simulate, train, eval or ladder), checked for its command and the
    fields every reader uses; whether a train or eval config is a valid configuration of its
    scheme is manip.study.experiments.read_config's question."""
    path = Path(run) / "config.json"
    cfg = read_json(path)
    command = cfg.get("command")
    if command == "simulate":
        check_shape(path, cfg, {"model": str, "seconds": NUM, "objects": [{"name": str, **_PAYLOAD}]})
        return cfg
    if command not in ("train", "eval", "ladder"):
        raise InputError(f"{path}: not a config.json of manip (its command is {str(command)[:40]!r}, expected "
                         "simulate, train, eval or ladder)")
    if command == "eval":
        check_shape(path, cfg, {"trained_run": str, "set": str})
    if command == "ladder":  # a user's estimator on the ladder's test holds (manip.ladder.external)
        check_shape(path, cfg, {"estimator_source": str})
    return cfg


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
    commit = None
    with contextlib.suppress(Exception):
        repo = Path(__file__).resolve().parents[2]
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5).stdout.strip() or None
    return {"manip": _version(), "git_commit": commit, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "python": platform.python_version(), "machine": platform.machine(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _version() -> str | None:
    """manip's version as installed (None when run from a checkout that is not installed)."""
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        return importlib.metadata.version("manip")
    return None


def differing_settings(a: dict, b: dict, also=()) -> list[str]:
    """The keys (sorted) where two config.json records differ in what makes a run's results:
    the command, threads (they never change results), the metadata and ``also`` aside."""
    ignored = {"command", "threads", *_metadata_keys(), *also}
    return sorted(k for k in (set(a) | set(b)) - ignored if a.get(k) != b.get(k))


@functools.lru_cache(maxsize=1)
def _metadata_keys() -> frozenset:
    return frozenset(metadata())


class StopRequest:
    """While active, SIGINT and SIGTERM set ``requested`` instead of killing the process, so a
    long run can write a checkpoint and a valid partial run folder before it exits."""

    def __init__(self):
        self.requested = None  # the signal number once one arrived

    def __enter__(self):
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handle(self, signum, frame):
        if self.requested is not None:  # a second signal: give up at once
            raise KeyboardInterrupt
        self.requested = signum

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def save_checkpoint(path: Path, obj: dict) -> None:
    """torch.save, atomically."""
    import torch

    _atomic(path, lambda f: torch.save(obj, f))


CHECKPOINT_FIELDS = {"config": str, "sim": dict, "recorder": dict, "wall_seconds": (int, float)}


def load_checkpoint(path: Path) -> dict:
    """checkpoint.pt (torch.load, weights only), checked for the fields a training loop writes."""
    import torch

    try:
        ckpt = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{path}: no checkpoint here (is this a run folder?)") from None
    except Exception as exc:
        raise InputError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {str(exc)[:200]})") from None
    if not isinstance(ckpt, dict):
        raise InputError(f"{path}: not a checkpoint of manip (a {type(ckpt).__name__}, not a dict)")
    return check_shape(path, ckpt, CHECKPOINT_FIELDS)


def progress(total: float, initial: float, desc: str, quiet: bool = False):
    """A progress bar over simulated seconds (stderr)."""
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="sim s", dynamic_ncols=True, mininterval=1.0,
                smoothing=0.1, disable=quiet)


def relative(path, base) -> str:
    """``path`` relative to the folder ``base`` (POSIX form), for what a run folder, a report or a
    reproduction records, so that it still holds when the folder is copied elsewhere."""
    return Path(os.path.relpath(Path(path).resolve(), Path(base).resolve())).as_posix()
