"""A user's estimator class from ``FILE.py:CLASS`` (for `manip ladder`), loaded without importing
anything heavy first, so that a wrong name fails at once in one line."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from ..errors import InputError


def load_estimator(target: str) -> tuple[type, str]:
    """The class named by ``FILE.py:CLASS`` and that text; one line of InputError if the file or
    the class is missing, the file does not import, or the class lacks reset and update. While
    the file is imported its folder is first on sys.path (then removed), so that it can import
    modules beside it."""
    path_text, sep, name = str(target).rpartition(":")
    if not sep or not path_text or not name:
        raise InputError(f"estimator {target!r}: expected FILE.py:CLASS, such as examples/rls.py:RLS")
    path = Path(path_text)
    if not path.is_file():
        raise InputError(f"estimator {target!r}: no file {path}")
    mod_name = f"manip_user_estimator_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise InputError(f"estimator {target!r}: {path} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # so that dataclasses and pickling inside the user's file work
    folder = str(path.resolve().parent)
    sys.path.insert(0, folder)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # the user's file: any failure to import is bad input
        sys.modules.pop(mod_name, None)
        raise InputError(f"estimator {target!r}: {path} does not import ({type(exc).__name__}: {exc})") from None
    finally:
        if folder in sys.path:
            sys.path.remove(folder)
    cls = getattr(module, name, None)
    if cls is None:
        found = sorted(k for k, v in vars(module).items() if isinstance(v, type) and v.__module__ == mod_name)
        raise InputError(f"estimator {target!r}: {path} has no {name!r}" +
                         (f" (its classes: {', '.join(found)})" if found else ""))
    if not isinstance(cls, type) or not all(callable(getattr(cls, m, None)) for m in ("reset", "update")):
        raise InputError(f"estimator {target!r}: {name} is not a class with methods reset(spec) and "
                         "update(q, qd, qdd, u)")
    return cls, str(target)
