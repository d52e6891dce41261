"""Kill trials for tests/test_hardening.py, run as `python tests/kill_harness.py FOLDER SPEC...`.

Imports manip once, trains FOLDER/reference uninterrupted, then per SPEC (a MANIP_TEST_KILL_AT value) forks a child that
runs `manip train ARGS --out FOLDER/<i>` with MANIP_TEST_KILL_AT=SPEC (the child SIGKILLs
itself there), then a second child that runs `manip train --resume FOLDER/<i>`. Forking saves
the import and the compile cache load per trial (seconds each). Prints one JSON line per trial:
the spec, the first child's exit status (the reference's line gives its count of atomic writes), the
resume's exit code and its stderr."""
from __future__ import annotations

import json
import os
import sys

from manip import cli

TRAIN = ["train", "gating-somatic", "--seeds", "2", "--sim-seconds", "10", "--set", "test_seconds=2",
         "--set", "checkpoint_every=2", "--set", "trace_seconds=2", "--quiet"]


def in_child(argv: list[str], kill_at: str | None, stderr: str) -> int:
    """cli.main(argv) in a forked child; its exit status (-9 when it killed itself)."""
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            fd = os.open(stderr, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 2)
            if kill_at:
                os.environ["MANIP_TEST_KILL_AT"] = kill_at
            code = cli.main(argv)
        except BaseException:
            import traceback

            traceback.print_exc()
        finally:
            sys.stderr.flush()
            os._exit(code)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def main(folder: str, specs: list[str]) -> None:
    from manip.runs import folders

    ref = os.path.join(folder, "reference")  # uninterrupted, in this process: also warms the caches for the children
    code = cli.main(TRAIN + ["--out", ref])
    print(json.dumps({"spec": "reference", "run": ref, "killed": code, "writes": folders._writes[1]}), flush=True)
    for i, spec in enumerate(specs):
        run = os.path.join(folder, f"t{i}")
        err = os.path.join(folder, f"t{i}.stderr")
        killed = in_child(TRAIN + ["--out", run], spec, err)
        resumed = in_child(["train", "--resume", run, "--quiet"], None, err)
        print(json.dumps({"spec": spec, "run": run, "killed": killed, "resumed": resumed,
                          "stderr": open(err).read()}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
