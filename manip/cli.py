"""The `manip` command. Each command imports what it needs when it runs, so that `manip --help`
and `manip verify` start without loading torch, numba or matplotlib."""
from __future__ import annotations

import argparse
import json
import sys

from .errors import InputError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        raise InputError(message)


def _nonneg_int(s):
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {s!r}")
    return v


def _pos_int(s):
    v = _nonneg_int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {s!r}")
    return v


def _pos_float(s):
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {s!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {s!r}")
    return v


def _cmd_verify(args) -> int:
    from .physics import verify

    r = verify.run(args.states, args.seed)
    print(json.dumps(r, indent=2) if args.json else verify.format_table(r))
    return 0 if r["ok"] else 1


def _cmd_bound(args) -> int:
    from .estimators import bound
    from .physics import sensors
    from .physics.payloads import parse_objects

    if args.model not in ("arm", "cart"):
        raise InputError(f"--model {args.model!r}: expected arm or cart")
    noise = "realistic"
    for a in args.set or ():
        name, sep, value = a.partition("=")
        if name.strip().replace("-", "_") != "sensor_noise" or not sep:
            raise InputError(f"--set {a[:60]!r}: manip bound takes --set sensor_noise=S alone")
        noise = value.strip()
    spec = sensors.parse(noise, args.model)
    if spec.exact:
        raise InputError(f"sensor_noise={noise}: exact sensing has no bound (zero noise); give realistic, encoder or "
                         "sq,sv,sa")
    obj = parse_objects([args.object])[0]
    if args.model == "cart" and (obj.B or obj.K):
        raise InputError(f"object {obj.name}: the cart's experiments know B = K = 0; give NAME=M,0,0")
    # an object with shape: its six linear parameters unknown (cx, cy in metres), else M, B, K (the cart: M)
    result = bound.proxy_bound(model=args.model, payload=obj, sigma=spec.q_error_std, seconds=args.seconds,
                               estimate="rigid" if obj.has_shape else None)
    if args.json:
        print(json.dumps(result))
        return 0
    shape = f", cx {obj.cx:g} m, cy {obj.cy:g} m, I_com {obj.I_com:g} kg m^2" if obj.has_shape else ""
    print(f"Cramer-Rao bound std of {obj.name} ({obj.M:g} kg, {obj.B:g} N s/m, {obj.K:g} N/m{shape}) on the "
          f"{args.model}, q error std {spec.q_error_std:.3g} ({noise}), the switch at the start of root seed 0's "
          "desired trajectory;\ncommand: PD feedback plus the bare plant's feedforward on the exact state (in a run, "
          "each hold's bound comes from that rung's own command); relative, cx and cy in mm")
    params = [k for k in result if k != "seconds"]
    print("  t [s]  " + "  ".join(f"{p:>9s}" for p in params))
    for i, t in enumerate(result["seconds"]):
        cells = ["inf" if result[p][i] is None else f"{1000 * result[p][i]:.3g} mm" if p in ("cx", "cy") else
                 f"{100 * result[p][i]:.3g} %" for p in params]
        print(f"  {t:5.2f}  " + "  ".join(f"{c:>9s}" for c in cells))
    return 0


def _cmd_simulate(args) -> int:
    from .physics.payloads import parse_objects
    from .runs.simulate import SimulateConfig, simulate
    from .show.figures import run_figures

    cfg = SimulateConfig(model=args.model, objects=parse_objects(args.object), seconds=args.seconds,
                         seed=args.seed, model_file=args.model_file)
    out = simulate(cfg, args.out)
    run_figures(out)
    print(f"wrote {out}")
    return 0


def _scheme_of_run(run) -> object:
    """The scheme package of a train or eval run folder (its config.json checked)."""
    from .study.experiments import read_config, scheme_of_config

    cfg = read_config(_run_dir(run))
    if cfg["command"] == "simulate":
        raise InputError(f"{run}: a simulate folder, not a trained run")
    if cfg["command"] == "ladder":
        raise InputError(f"{run}: a manip ladder folder (your estimator's test holds), not a trained run")
    return scheme_of_config(cfg)


def _run_dir(run):
    """RUN as a Path, if it is a folder."""
    from pathlib import Path

    if not Path(run).is_dir():
        raise InputError(f"{run}: not a folder (is this a run folder?)")
    return Path(run)


def _check_run(run) -> None:
    """A run folder's config.json and summary.json are what their names say."""
    from .runs import folders
    from .study.experiments import read_config

    read_config(_run_dir(run))
    folders.read_summary(run)


def _cmd_train(args) -> int:
    import dataclasses

    from .physics.payloads import parse_objects
    from .show.figures import run_figures
    from .study.experiments import configure

    if args.resume:
        if args.experiment or args.object or args.set or args.out or args.seeds or args.seed is not None \
                or args.sim_seconds:
            raise InputError("--resume RUN continues a run as it was configured: give it no other option")
        out = _scheme_of_run(args.resume).train(resume=args.resume, quiet=args.quiet)
    else:
        cfg, scheme = configure(args.experiment, args.set, args.seeds, args.seed, args.sim_seconds)
        if args.object:
            cfg = dataclasses.replace(cfg, objects=parse_objects(args.object))
        out = scheme.train(cfg, args.out, quiet=args.quiet)
    summary = json.loads((out / "summary.json").read_text())
    if summary["status"] == "complete":
        run_figures(out)
    extra = f"; success rate {summary['success_rate']}" if "success_rate" in summary else ""
    print(f"wrote {out} ({summary['status']}{extra})")
    return 0 if summary["status"] == "complete" else 130


def _cmd_eval(args) -> int:
    from . import scheme1, scheme2
    from .physics.payloads import object_set, parse_objects
    from .runs import folders
    from .show.figures import run_figures

    scheme = _scheme_of_run(args.run)
    folders.read_summary(args.run)
    # Section 7: the run's own test objects seen with a misleading or an unknown cue, or tested
    # without the cue or without the evidence
    chosen = [name for name in scheme2.SECTION_7_TESTS if getattr(args, name.replace("-", "_"))]
    if chosen:
        if scheme is not scheme2 or args.object or args.objects:
            raise InputError("--mislead, --unknown-cue, --cue-off and --evidence-off test an estimation run's own "
                             "test objects: no --object(s)")
        shown, test, what = scheme2.SECTION_7_TESTS[chosen[0]]
        out = scheme2.evaluate(args.run, (), chosen[0], args.out, quiet=args.quiet, cue_shown=shown, test=test)
        run_figures(out)
        print(f"wrote {out} (test holds with {what})")
        return 0
    if args.object:
        objs, name = parse_objects(args.object), "custom"
    elif args.objects is None and scheme is scheme2:
        raise InputError(f"{args.run}: an estimation run needs the objects to test, --object NAME=M,B,K (repeatable)")
    else:
        name = {"unknown": "fig12"}.get(args.objects or "unknown", args.objects or "unknown")
        objs = object_set(name)
        name = "unknown" if name == "fig12" else name
    if scheme is scheme2:
        if args.test_seconds:
            raise InputError("--test-seconds is for gating runs; "
                             "an estimation run tests test_holds holds of test_hold s")
        out = scheme2.evaluate(args.run, objs, name, args.out, quiet=args.quiet)
        run_figures(out)
        summary = json.loads((out / "summary.json").read_text())
        print(f"wrote {out} (test holds on {', '.join(summary['objects'])})")
        return 0
    out = scheme1.evaluate(args.run, objs, name, args.out, args.test_seconds, quiet=args.quiet)
    run_figures(out)
    summary = json.loads((out / "summary.json").read_text())
    print(f"wrote {out} (unknown objects went to the nearest expert in a fraction {summary['nearest_rate']} of seeds)")
    return 0


def _size(s):
    """WIDTHxHEIGHT in pixels, each 16 to 4096 and even (H.264 needs even sizes)."""
    try:
        w, h = (int(v) for v in s.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {s[:40]!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT with even sides from 16 to 4096, got {s[:40]!r}")
    return (w, h)


def _cmd_render(args) -> int:
    from .show.render import render_feedback, render_run

    if args.run:
        if args.model or args.object:
            raise InputError("give either RUN or --model/--object, not both")
        _check_run(args.run)
        out, info = render_run(args.run, args.out, args.seconds, args.fps, args.size, progress=not args.quiet,
                               side_by_side=args.side_by_side)
    else:
        if args.side_by_side:
            raise InputError("--side-by-side compares a trained RUN before and after learning: give a RUN folder")
        from .physics.payloads import parse_objects
        from .physics.plant import model_info

        if not (args.model and args.object):
            raise InputError("give a RUN folder, or --model cart|arm and --object NAME[=M,B,K]")
        model_info(args.model)
        out = args.out or f"runs/feedback-{args.model}.mp4"
        out, info = render_feedback(args.model, parse_objects(args.object), args.seconds or 10.0, args.seed, out,
                                    args.fps, args.size, progress=not args.quiet)
    print(f"wrote {out}: {info['frames']} frames, {info['width']}x{info['height']}, {info['fps']} fps, "
          f"{info['seconds']:.2f} s; rendered at {info['render_fps']:.0f} frames/s")
    return 0


def _cmd_bench(args) -> int:
    from .bench import speed

    r = speed.run(quick=args.quick)
    print(json.dumps(r, indent=2) if args.json else speed.format_table(r))
    return 0


def _cmd_report(args) -> int:
    from pathlib import Path

    from .runs import folders
    from .study import report
    from .study.sweep import read_sweep

    found = report.find_runs(args.runs)
    for run in found:
        if (Path(run) / "objects_experts.json").exists():  # Section 6.3's study: its two sweeps
            folders.read_json(Path(run) / "objects_experts.json")
            for sub in ("scheme1", "scheme2"):
                read_sweep(Path(run) / sub)
        elif (Path(run) / "noise.json").exists():  # the noise study: its sweeps
            path = Path(run) / "noise.json"
            for row in folders.check_shape(path, folders.read_json(path), {"rows": [{"run": str}]})["rows"]:
                read_sweep((Path(run) / row["run"]).parent.parent)
        elif (Path(run) / "sweep.json").exists():
            read_sweep(run)
        else:
            _check_run(run)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: a file, not a folder")
    if not out.exists():
        folders.check_new_run_dir(out)  # a place we may create it in
    md, page = report.build(found, out)
    print(f"wrote {md} and {page}")
    return 0


def _cmd_reproduce(args) -> int:
    from .study.reproduce import reproduce

    out = reproduce(args.out, quick=args.quick, quiet=args.quiet, full=args.full)
    print(f"wrote {out}: report.md, report.html, one run folder and test.mp4 per experiment")
    return 0


def _cmd_sweep(args) -> int:
    from .study.sweep import SweepSpec, sweep

    spec = SweepSpec(args.experiment, tuple(args.grid), args.zip, args.seeds, args.seed, args.sim_seconds,
                     tuple(args.set or ()), args.executor, args.workers, args.slurm_partition, args.slurm_time,
                     args.slurm_cpus)
    record = sweep(spec, args.out, quiet=args.quiet)
    counts = {k: sum(c["status"] == k for c in record["cells"]) for k in ("complete", "failed", "pending")}
    for c in record["cells"]:
        m = c["metrics"] or {}
        shown = ", ".join(f"{k} {m[k]:.3g}" for k in ("success_rate", "ufb_ratio_median", "gain_median")
                          if m.get(k) is not None)
        print(f"  {c['run']}: {c['status']}" + (f" ({shown})" if shown else "")
              + (f": {c['error']}" if c["error"] else ""))
        if "job" in c:
            print(f"    SLURM job {c['job']['id']}")
    print(f"wrote {args.out}/sweep.json, sweep.csv, sweep.png: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    if counts["pending"] and args.executor == "slurm":
        print("the same command again collects the results")
    return 1 if counts["failed"] else 0


def _cmd_ladder(args) -> int:
    from .study.estimator_file import load_estimator

    cls, target = load_estimator(args.estimator)  # before the heavy imports: a wrong name fails at once
    from .study import ladder

    record = ladder.run(cls, target, args.model, args.set or (), args.out)  # checks --model
    print(ladder.format_table(record))
    print(f"wrote {record['out']}: {', '.join(record['runs'])} and ladder.json (manip report {record['out']} --out DIR "
          "renders them)")
    return 0


def _cmd_plot(args) -> int:
    from .show.figures import run_figures

    _check_run(args.run)
    written = run_figures(args.run)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _add_verify(sub) -> None:
    """`manip verify`."""
    p = sub.add_parser("verify", help="check eqns 10-17 (Psi) and the cart's dynamics against mj_inverse")
    p.add_argument("--states", type=_pos_int, default=1000, help="random states to check (default 1000)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the random states (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_verify)


def _add_bound(sub) -> None:
    """`manip bound`."""
    p = sub.add_parser("bound", help="the Cramer-Rao bound of one object's parameters against time after a switch, "
                                     "from the measured q (before training anything)")
    p.add_argument("--model", default="arm", help="arm (M, B, K) or cart (M); default arm")
    p.add_argument("--object", required=True, metavar="NAME=M,B,K", help="the object held after the switch "
                                                                        "(kg, N s/m, N/m), or a paper name")
    p.add_argument("--set", action="append", metavar="sensor_noise=S",
                   help="the sensing (manip.physics.sensors; default realistic)")
    p.add_argument("--seconds", type=_pos_float, default=1.0, help="last probe time after the switch [s] (default 1)")
    p.add_argument("--json", action="store_true", help='print {"seconds": [...], "<param>": [...]}')
    p.set_defaults(func=_cmd_bound)


def _add_simulate(sub) -> None:
    """`manip simulate`."""
    p = sub.add_parser("simulate", help="feedback-only control of one plant; writes a run folder with Fig. 3")
    p.add_argument("--model", default="cart", help="cart | arm (default cart)")
    p.add_argument("--object", action="append", metavar="NAME[=M,B,K]", required=True,
                   help="object to hold (repeatable: they take turns, 1 s each); a paper name "
                        "(alpha, beta, gamma, alpha*, beta*, alpha', beta', gamma') or NAME=M,B,K in kg, N s/m, N/m")
    p.add_argument("--seconds", type=_pos_float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="root seed (default 0)")
    p.add_argument("--out", help="run folder to create (default runs/simulate-<model>-<time>)")
    p.add_argument("--model-file", help="use this MJCF file instead of the packaged model")
    p.set_defaults(func=_cmd_simulate)


def _add_train(sub) -> None:
    """`manip train`."""
    p = sub.add_parser("train", help="train an experiment into a run folder: gating-somatic, gating-visual, "
                                     "gating-both (scheme 1), estimation-cart, estimation-arm, "
                                     "estimation-arm-learned (scheme 2)")
    p.add_argument("experiment", nargs="?", help="experiment name")
    p.add_argument("--seeds", type=_pos_int, help="independent seeds batched in one process (default: 16 or 8)")
    p.add_argument("--seed", type=_nonneg_int, help="root seed (default 0)")
    p.add_argument("--sim-seconds", type=_pos_float, help="learning phase length [s]")
    p.add_argument("--object", action="append", metavar="NAME[=M,B,K]",
                   help="replaces the default object set (repeatable)")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="set any config field (repeatable)")
    p.add_argument("--out", help="run folder to create (default runs/<experiment>-<time>)")
    p.add_argument("--resume", metavar="RUN", help="continue an interrupted run exactly where it stopped")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)


def _add_eval(sub) -> None:
    """`manip eval`."""
    p = sub.add_parser("eval", help="test phase of a trained run on other objects (Section 4.4; scheme 2: recognition)")
    p.add_argument("run", help="a trained run folder")
    p.add_argument("--objects", help="object set: unknown (alpha' beta' gamma', Fig. 12; the default for a gating "
                                     "run), fig6, fig8, fig10")
    p.add_argument("--object", action="append", metavar="NAME[=M,B,K]", help="custom objects instead (repeatable)")
    p.add_argument("--test-seconds", type=_pos_float, help="gating runs: test phase length [s] (default: the run's)")
    look = p.add_mutually_exclusive_group()
    look.add_argument("--mislead", action="store_true", help="Section 7: the run's own test objects, each shown with "
                                                             "the next class's cue (the correction)")
    look.add_argument("--unknown-cue", action="store_true", help="Section 7: the run's own test objects, each shown "
                                                                 "with the cue no class uses (the fallback)")
    look.add_argument("--cue-off", action="store_true", help="Section 7: an integrated run's own test objects on "
                                                             "the somatic evidence alone (as if trained with cue=off)")
    look.add_argument("--evidence-off", action="store_true", help="Section 7: an integrated run's own test objects on "
                                                                  "the visual prior alone (as if trained with "
                                                                  "evidence=off)")
    p.add_argument("--out", help="folder to create (default RUN/eval-<set>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_eval)


def _add_render(sub) -> None:
    """`manip render`."""
    p = sub.add_parser("render", help="MP4 of a run's test phase, or of feedback control of one payload (EGL)")
    p.add_argument("run", nargs="?", help="a run folder (trained with manip train)")
    p.add_argument("--out", help="MP4 file (default RUN/test.mp4)")
    p.add_argument("--seconds", type=_pos_float, help="length [s] (default: all the run recorded)")
    p.add_argument("--fps", type=_pos_int, default=30, help="frames per second (default 30)")
    p.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--model", help="without RUN: cart | arm under feedback control only")
    p.add_argument("--object", action="append", metavar="NAME[=M,B,K]", help="without RUN: object(s), 1 s each")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="without RUN: trajectory seed")
    p.add_argument("--side-by-side", action="store_true",
                   help="with RUN: seed 0 before learning (scheme 2: feedback only) beside after learning, "
                        "one MP4 twice as wide as --size (default RUN/side_by_side.mp4)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_render)


def _add_bench(sub) -> None:
    """`manip bench`."""
    p = sub.add_parser("bench", help="speed of the training loops against the physics (prints its figures)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="short measurements (less precise)")
    p.set_defaults(func=_cmd_bench)


def _add_report(sub) -> None:
    """`manip report`."""
    p = sub.add_parser("report", help="Markdown + HTML report: the paper's values beside ours, per run")
    p.add_argument("runs", nargs="+", help="run folders (or folders holding run folders)")
    p.add_argument("--out", required=True, help="folder for report.md and report.html")
    p.set_defaults(func=_cmd_report)


def _add_reproduce(sub) -> None:
    """`manip reproduce`."""
    p = sub.add_parser("reproduce", help="every experiment at its default budget, then the report and videos")
    p.add_argument("--out", help="folder to create (default runs/reproduce-<time>)")
    p.add_argument("--quick", action="store_true", help="tiny budgets: checks the pipeline, reproduces nothing")
    p.add_argument("--full", action="store_true",
                   help="also the learned-Psi experiments, objects with shape, the integrated cart, the ladder under "
                        "sensor noise and the studies (the report's last section lists them)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_reproduce)


def _add_sweep(sub) -> None:
    """`manip sweep`."""
    p = sub.add_parser("sweep", help="a grid of settings of one experiment, a run folder per cell (local pool, "
                                      "submitit locally or on SLURM); the same command again resumes")
    p.add_argument("experiment", help="experiment name (as for train)")
    p.add_argument("--grid", action="append", required=True, metavar="FIELD=v1,v2,...",
                    help="values of a config field (repeatable; cells are the product); tuples and object sets as "
                         "a JSON list: 'traj_std=[[0.3,0.3],[0.5,0.5]]', 'objects=[\"fig6\",\"fig8\"]'")
    p.add_argument("--zip", action="store_true", help="pair the grids (equal lengths) instead of their product")
    p.add_argument("--seeds", type=_pos_int, help="seeds per cell (default: the experiment's)")
    p.add_argument("--seed", type=_nonneg_int, help="root seed of every cell (default 0)")
    p.add_argument("--sim-seconds", type=_pos_float, help="learning phase length of every cell [s]")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="set a config field in every cell")
    p.add_argument("--out", required=True, help="sweep folder (the same again continues it)")
    p.add_argument("--executor", default="local", choices=("local", "submitit-local", "slurm"),
                    help="local: a process pool (default); submitit-local: submitit's local executor; slurm: a "
                         "SLURM job array through submitit (prints the job ids and returns)")
    p.add_argument("--workers", type=_pos_int, help="cells at once (default: cores / threads per run)")
    p.add_argument("--slurm-partition", help="SLURM partition")
    p.add_argument("--slurm-time", type=_pos_int, default=60, help="SLURM time limit per cell [min] (default 60)")
    p.add_argument("--slurm-cpus", type=_pos_int, default=1, help="CPUs per SLURM job (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


def _add_ladder(sub) -> None:
    """`manip ladder`."""
    p = sub.add_parser("ladder", help="score your own estimator (a Python class: reset(spec), update(q, qd, qdd, "
                                       "u)) on the scheme-2 ladder's test holds, beside the true-parameter and "
                                       "least-squares rungs")
    p.add_argument("estimator", metavar="FILE.py:CLASS", help="the file and the class in it (README, 'Bring your own "
                                                                "estimator')")
    p.add_argument("--model", default="arm", help="arm (estimation-arm's test holds, M, B, K) or cart "
                                                    "(estimation-cart's, M); default arm")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE",
                    help="set a field of the experiment's config, as for train (seeds, seed, sensor_noise, "
                         "test_holds, window, ...; repeatable)")
    p.add_argument("--out", help="folder to create (default runs/ladder-<CLASS>-<time>)")
    p.set_defaults(func=_cmd_ladder)


def _add_plot(sub) -> None:
    """`manip plot`."""
    p = sub.add_parser("plot", help="redraw a run folder's figures from its files")
    p.add_argument("run")
    p.set_defaults(func=_cmd_plot)


COMMANDS = (_add_verify, _add_bound, _add_simulate, _add_train, _add_eval, _add_render, _add_bench, _add_report,
            _add_reproduce, _add_sweep, _add_ladder, _add_plot)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="manip", description="Gomi & Kawato (1993) on MuJoCo: modular networks that learn "
                                            "to recognise and control manipulated objects.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in COMMANDS:
        add(sub)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as exc:
        print(f"manip: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("manip: interrupted", file=sys.stderr)
        return 130
