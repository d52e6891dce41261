"""`manip reproduce`: every experiment at its default budget and the scheme-2 ladder beside it,
the arm's history network under realistic sensor noise, Section 7's integrated scheme on the arm
with its two rungs and hard cases (tests of the integrated run), then the report and one video per
experiment, into one folder;
``--full`` adds the learned-Psi experiments, the ladder under each noisy sensing setting (the
output-error rung with it), what model error and sensor delay cost, the noise curve, the
integrated scheme on the cart, objects with shape (Section 6.3) and the noisy history network on
the weak form's evidence (its default before)."""
from __future__ import annotations

import dataclasses
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from .. import scheme1, scheme2
from ..errors import InputError
from ..physics.payloads import object_set
from ..runs import folders
from ..show.figures import run_figures
from ..show.render import render_run
from . import noise, report
from .objects_experts import study

# The scheme-2 ladder beside each estimation experiment (issue "Scheme 2 measured against what the
# signals allow"): (run name suffix, config changes, seeds or None for the experiment's own).
# Estimators that do not learn skip the learning phase; the supervised oracle runs 2 seeds and
# 2000 s to keep `manip reproduce` within 15 min (its errors change little after 2000 s and are
# orders of magnitude from its neighbours').
LADDER = (("true", dict(estimator="true"), None),
          ("least-squares", dict(estimator="least-squares"), None),
          ("least-squares-0.25", dict(estimator="least-squares", window=0.25), None),
          ("window-fit", dict(estimator="window-fit"), None),
          ("adaptive", dict(estimator="adaptive"), None),
          ("composite", dict(estimator="composite"), None),
          ("supervised", dict(estimator="supervised", sim_seconds=2000.0), 2))
FULL_ONLY = ("estimation-arm-learned", "estimation-arm-history-learned",  # learned Psi: behind --full
             "estimation-arm-history-structured", "monolithic-both",
             "integrated-cart",  # Section 7 on the cart, with its rungs and hard cases (scheme2.SECTION_7_TESTS)
             "estimation-arm-rigid", "estimation-arm-rigid-history",  # objects with shape (Section 6.3)
             # so that the default stays within 10 min here with Section 7 on the arm in it (docs/speed.md):
             "gating-both", "gating-visual", "monolithic-somatic",  # Figs 8, 10 and Section 6.4's single network
             "estimation-cart",  # the cart's estimation network (its ladder's other rungs stay)
             "gating-somatic-exact", "estimation-cart-fel-4seeds", "estimation-cart-exact-4seeds",  # Section 6.2
             "estimation-cart-supervised", "estimation-arm-supervised")  # the ladder's supervised oracle
# what --full adds beyond FULL_ONLY's experiments (plan, reproduce)
FULL_STUDIES = ("the ladder under realistic and encoder sensing, with the output-error rung",
                "the arm's history network and window-fit with model error and sensor delay",
                "Section 6.3's objects-experts study", "the noise curve",
                "the noisy history network on the weak form's evidence")
# Section 6.2's pairs (manip.study.claims): the same runs with the exact target. Scheme 1 beside
# gating-somatic itself; scheme 2 a cart pair of 4 seeds and 2000 s (criterion reached in
# about 100 s) to keep the default within 15 min.
EXACT_PAIRS = (("gating-somatic-exact", "gating-somatic", dict(quasi_target="exact")),
               ("estimation-cart-fel-4seeds", "estimation-cart", dict(seeds=4, sim_seconds=2000.0)),
               ("estimation-cart-exact-4seeds", "estimation-cart", dict(seeds=4, sim_seconds=2000.0,
                                                                         error_signal="exact")))
EVALUATED = ("gating-somatic", "monolithic-somatic", "monolithic-both")  # also tested on the unknown objects
# Per model, what each rung was tuned to. Adaptive gains: chosen by scripts/adaptive_grid.sh on
# training objects only (the least mean over M, B, K of the median error 0.5 s after a switch;
# gamma in 3 ... 1000 1/s, kappa in 1, 10); Lambda = kp / kd of the feedback (5 1/s), so that
# -K_D s is the PD feedback. Supervised: its best rate among 1e-4, 1e-3, 1e-2 in 2000 s runs (an
# oracle may have its best; the cart network's FEL rate, 3e-6, is far too small for it).
TUNED = {"cart": {"adaptive": dict(adapt_rate=30.0), "composite": dict(adapt_rate=10.0, composite_weight=10.0),
                  "supervised": dict(eta_est=1e-3)},
         "arm": {"adaptive": dict(adapt_rate=300.0), "composite": dict(adapt_rate=10.0, composite_weight=10.0)}}
SENSING = ("realistic", "encoder")  # the noisy settings of the --full ladder
NOISY_DEFAULT = ("estimation-arm-history", "realistic")  # the one noisy run of the default reproduction
# what the controller's model error and the sensors' delay cost (issue: measured, no target)
IMPERFECT = (("model-error-0.05", dict(model_error=0.05)), ("delay-0.01", dict(sensor_delay=0.01)))


def plan(quick: bool = False, full: bool = False) -> list[tuple[str, object, object]]:
    """(run name, config, scheme package) for each run: every experiment (but FULL_ONLY), the
    noise-free ladder of the cart and the arm, the arm's history network with realistic sensing,
    and with ``full`` FULL_ONLY, the ladder again under each setting of SENSING, and the arm's
    history network and window-fit with IMPERFECT models and sensors; ``quick``: tiny budgets (a
    smoke test of every experiment)."""
    out = [(k, v, scheme1) for k, v in scheme1.EXPERIMENTS.items()] + \
          [(k, v, scheme2) for k, v in scheme2.EXPERIMENTS.items()]
    for name, base, changes in EXACT_PAIRS:
        m = scheme1 if base in scheme1.EXPERIMENTS else scheme2
        out.append((name, dataclasses.replace(m.EXPERIMENTS[base], **changes), m))
    for model in ("cart", "arm"):
        base = scheme2.EXPERIMENTS[f"estimation-{model}"]
        out += [(f"estimation-{model}-{name}", dataclasses.replace(
            base, **changes, **TUNED[model].get(name, {}), seeds=seeds or base.seeds), scheme2)
            for name, changes, seeds in LADDER]
    name, setting = NOISY_DEFAULT
    out.append((f"{name}-{setting}", dataclasses.replace(scheme2.EXPERIMENTS[name], sensor_noise=setting), scheme2))
    if full:
        noisy = [(k, c) for k, c, m in out if m is scheme2 and c.psi == "analytic" and c.sensor_noise == "off"]
        noisy += [(f"estimation-{model}-least-squares-{w:g}", dataclasses.replace(
            scheme2.EXPERIMENTS[f"estimation-{model}"], estimator="least-squares", window=w))
            for model in ("cart", "arm") for w in (0.1, 0.5, 1.4)]
        noisy += [(f"estimation-{model}-output-error", dataclasses.replace(  # the rung at the bound: under noise
            scheme2.EXPERIMENTS[f"estimation-{model}"], estimator="output-error")) for model in ("cart", "arm")]
        out += [(f"{k}-{setting}", dataclasses.replace(c, sensor_noise=setting), scheme2) for setting in SENSING
                for k, c in noisy if (k, setting) != NOISY_DEFAULT]
        arm = {"estimation-arm-history": scheme2.EXPERIMENTS["estimation-arm-history"],
               "estimation-arm-window-fit": dataclasses.replace(scheme2.EXPERIMENTS["estimation-arm"],
                                                                estimator="window-fit")}
        out += [(f"{k}-realistic-{suffix}", dataclasses.replace(c, sensor_noise="realistic", **changes), scheme2)
                for suffix, changes in IMPERFECT for k, c in arm.items()]
        # the noisy history network on its evidence before issue 30, the weak form
        out.append(("estimation-arm-history-realistic-weak", dataclasses.replace(
            scheme2.EXPERIMENTS["estimation-arm-history"], sensor_noise="realistic", evidence="weak"), scheme2))
    if not (full or quick):
        out = [job for job in out if job[0] not in FULL_ONLY]
    if quick:
        small1 = dict(seeds=2, sim_seconds=4.0, test_seconds=3.0, trace_seconds=2.0)
        small2 = dict(seeds=2, sim_seconds=4.0, test_holds=1, test_hold=0.6, trace_seconds=2.0)
        out = [(k, dataclasses.replace(c, **(small1 if m is scheme1 else small2)), m) for k, c, m in out]
    return out


def reproduce(out: Path | None = None, quick: bool = False, quiet: bool = False, full: bool = False) -> Path:
    """Train every experiment and the ladder's rungs (module doc of `plan`), evaluate gating-somatic and the
    single networks on the unknown objects (Sections 4.4, 6.4), write the report and a video of each
    experiment's test phase (not of the rungs). Returns the folder.

    The runs go side by side, one per core (`_job`: a run on one thread, its figures, its evaluations
    and its video, in a process of its own), the longest first, so no core waits on another's
    Python; a seed's results do not depend on the thread count, so a run is what `manip train`
    gives. Each run's folder is complete when its job ends: a crash loses the runs under way only."""
    out = folders.check_new_run_dir(Path(out) if out else folders.default_run_dir("reproduce"))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    done, videos, seconds = [], {}, {}  # seconds: run name -> wall seconds (training, evaluation, figures)
    planned = plan(quick, full)
    jobs = sorted(planned, key=lambda job: -_cost(job[1]))
    cores = min(len(jobs), os.cpu_count() or 1)
    # spawned: no fork of a threaded process
    with ProcessPoolExecutor(cores, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_job, name, cfg, scheme.__name__.rsplit(".", 1)[-1], out, quick): name
                   for name, cfg, scheme in jobs}
        if not quiet:
            print(f"manip reproduce: {len(jobs)} runs, {cores} side by side, the longest first", file=sys.stderr)
        for i, future in enumerate(as_completed(futures)):
            runs, filmed, spent = future.result()
            done += runs
            for key, sec in spent.items():
                seconds[key] = seconds.get(key, 0.0) + sec
            for run, (video, error) in filmed.items():
                videos[folders.relative(run, out)] = folders.relative(video, out) if video else f"no video: {error}"
                if error:
                    print(f"manip: {run.name}: no video ({error})", file=sys.stderr)
            if not quiet:
                name = futures[future]
                print(f"manip reproduce: [{i + 1}/{len(jobs)}] {name} done ({spent[name]:.0f} s), "
                      f"{time.perf_counter() - t0:.0f} s in", file=sys.stderr)
    order = {name: i for i, (name, _, _) in enumerate(planned)}  # the report keeps the plan's order
    done.sort(key=lambda run: (order.get(folders.relative(run, out).split("/")[0], len(order)), str(run)))

    def timed(name, make):
        return _timed(seconds, name, make)

    if full or quick:  # Section 6.3: two sweeps and their evaluations; the noise curve (each on every core)
        done.append(timed("objects-experts", lambda: study(out / "objects-experts", quick=quick, quiet=quiet)))
        done.append(timed("noise", lambda: noise.study(out / "noise", quick=quick, quiet=quiet)))
    folders.write_json(out / "reproduce.json", {
        "runs": [folders.relative(r, out) for r in done], "wall_seconds_per_run": seconds, "cores": cores,
        "wall_seconds": time.perf_counter() - t0, "quick": quick, "full": full, "videos": videos,
        "full_adds": [] if full else [*FULL_ONLY, *FULL_STUDIES],
        **folders.metadata()})  # the report reads the runs' times from it
    timed("report", lambda: report.build(done, out, verify_states=100 if quick else 1000))
    folders.write_json(out / "reproduce.json", {**folders.read_json(out / "reproduce.json"),
                                                "wall_seconds_per_run": seconds,
                                                "wall_seconds": time.perf_counter() - t0})
    return out


def _timed(seconds: dict, key: str, make):
    """make()'s result, its wall seconds added to seconds[key]."""
    t = time.perf_counter()
    result = make()
    seconds[key] = seconds.get(key, 0.0) + time.perf_counter() - t
    return result


def _cost(cfg) -> float:
    """A run's expected core-seconds, for the order of the jobs (longest first): seed-seconds
    simulated (no learning phase for a scheme-2 rung that learns nothing: it skips it), five times
    as many under sensor noise (the output-error evidence)."""
    learning = cfg.sim_seconds if getattr(cfg, "learns", True) else 0.0
    simulated = learning + getattr(cfg, "test_seconds", 0.0) + getattr(cfg, "test_holds", 0) * getattr(
        cfg, "test_hold", 0.0) * 10
    return cfg.seeds * simulated * (5.0 if getattr(cfg, "sensor_noise", "off") != "off" else 1.0)


def _job(name: str, cfg, scheme_name: str, out: Path, quick: bool) -> tuple[list[Path], dict, dict]:
    """One run of the plan on one core: train ``cfg`` (one thread) into out/name, draw its figures,
    evaluate it where EVALUATED or scheme2.SECTION_7_TESTS say, and film the experiments and evaluations. Returns
    (its run folders, {filmed folder: (video, error)}, {name: wall seconds}), figures included."""
    scheme = {"scheme1": scheme1, "scheme2": scheme2}[scheme_name]
    seconds, runs, filmed = {}, [], []

    def timed(key, make):
        return _timed(seconds, key, make)

    run = timed(name, lambda: scheme.train(dataclasses.replace(cfg, threads=1), out / name, quiet=True))
    timed(name, lambda: run_figures(run))
    runs.append(run)
    if name in scheme.EXPERIMENTS:
        filmed.append(run)
    if name in EVALUATED:
        ev = timed(f"{name}/eval-unknown", lambda: scheme1.evaluate(
            run, object_set("fig12"), "unknown", quiet=True, test_seconds=3.0 if quick else None))
        timed(f"{name}/eval-unknown", lambda: run_figures(ev))
        filmed.append(ev)
        runs.append(ev)
    section_7 = scheme2.SECTION_7_TESTS if name in ("integrated-arm", "integrated-cart") else {}
    for set_name, (shown, test, _) in section_7.items():
        ev = timed(f"{name}/eval-{set_name}", lambda: scheme2.evaluate(run, (), set_name, quiet=True, cue_shown=shown,
                                                                       test=test))
        timed(f"{name}/eval-{set_name}", lambda: run_figures(ev))
        runs.append(ev)
    t = time.perf_counter()
    videos = {r: _film(r, 1.0 if quick else None) for r in filmed}
    if videos:
        seconds["videos"] = time.perf_counter() - t
    return runs, videos, seconds


def _film(run: Path, seconds: float | None) -> tuple[Path | None, str | None]:
    """test.mp4 of a run's test phase: (its path, None), or (None, why not) for a run whose video
    cannot be made (e.g. seed 0 diverged: the run still counts)."""
    try:
        return render_run(run, run / "test.mp4", seconds=seconds, progress=False)[0], None
    except InputError as exc:
        return None, str(exc)
