"""Issue 13: property-based tests (hypothesis) over every parser and loader of user input.
Property: any input parses to a valid value or raises manip.errors.InputError with a one-line
message; never another exception. Derandomized, so CI sees the same cases every run."""
import dataclasses
import io
import json
import math
import string

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from manip import cli, scheme1, scheme2
from manip.errors import InputError
from manip.physics.payloads import OBJECTS, Payload, parse_object, parse_objects
from manip.runs import folders, loop
from manip.scheme1.training import KIND as GATING_KIND
from manip.study import report, sweep
from manip.study.experiments import apply_overrides, read_config

SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
CASES = {}  # test name -> examples run (checked by the last test: at least 2000 in all)


def count(name):
    CASES[name] = CASES.get(name, 0) + 1


def rejects_in_one_line(fn, *args, **kwargs):
    """fn(*args) returns a value, or raises InputError with a one-line message; nothing else."""
    try:
        return fn(*args, **kwargs)
    except InputError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg and "\r" not in msg, repr(msg)
        return None


number_text = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                        st.sampled_from(["", " ", "nan", "-inf", "1e999", "-0", "0x10", "1_0", "١٢", "1,2", "true",
                                         "none", "None", "\n", "1\n2", "\x00", "９"]))
any_text = st.one_of(st.text(max_size=30), st.text(string.printable, max_size=30), number_text)
json_leaf = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=10))
json_doc = st.recursive(json_leaf, lambda c: st.one_of(st.lists(c, max_size=4),
                                                        st.dictionaries(st.text(max_size=8), c, max_size=4)),
                        max_leaves=12)


def valid_payload(p: Payload) -> None:
    assert p.name and p.M > 0 and p.B >= 0 and p.K >= 0 and all(map(math.isfinite, p.params))


@settings(max_examples=400, **SETTINGS)
@given(st.one_of(any_text, st.sampled_from(list(OBJECTS)),
                 st.tuples(any_text, number_text, number_text, number_text)
                 .map(lambda t: f"{t[0]}={t[1]},{t[2]},{t[3]}")))
def test_object_option(spec):
    count("object")
    p = rejects_in_one_line(parse_object, spec)
    if p is not None:
        valid_payload(p)


@settings(max_examples=200, **SETTINGS)
@given(st.lists(st.one_of(st.sampled_from(list(OBJECTS)), st.text(max_size=12).map(lambda n: n + "=1,2,3")),
                max_size=5))
def test_object_options(specs):
    count("objects")
    objs = rejects_in_one_line(parse_objects, specs)
    if objs is not None:
        assert len({o.name for o in objs}) == len(objs) == len(specs)
        assert [o.cue for o in objs] == list(range(len(objs)))


@settings(max_examples=300, **SETTINGS)
@given(st.one_of(st.text(max_size=10), st.integers(), st.none()), *(st.one_of(json_leaf, st.integers(10**300, 10**400),
                                                                              st.fractions()) for _ in "MBK"),
       st.one_of(st.none(), st.integers(-3, 40), st.floats(), st.booleans(), st.text(max_size=2)))
def test_payload(name, m, b, k, cue):
    count("payload")
    p = rejects_in_one_line(Payload, name, m, b, k, cue)
    if p is not None:
        valid_payload(p)
        assert p.cue is None or (isinstance(p.cue, int) and p.cue >= 0)


def _field_values(cfg_type):
    names = sorted(cfg_type.flat_types())
    values = st.one_of(any_text, st.lists(number_text, max_size=4).map(",".join), st.sampled_from(
        ["1", "0", "2", "0.5", "yes", "off", "M", "MBK", "arm", "cart", "visual", "both", "feedforward", "learned",
         "realistic", "0.1,0.2,0.3", "1,9", "3,3", "history", "least-squares", "network", "true"]))
    return st.lists(st.tuples(st.one_of(st.sampled_from(names), st.text(max_size=8)), values).map(
        lambda kv: f"{kv[0]}={kv[1]}"), min_size=1, max_size=3)


def _set_then_resolve(cfg, assignments):
    return apply_overrides(cfg, assignments).resolved()


@settings(max_examples=400, **SETTINGS)
@given(st.sampled_from(sorted(scheme1.EXPERIMENTS)), _field_values(scheme1.GatingConfig))
def test_set_gating_fields(experiment, assignments):
    count("set gating")
    cfg = rejects_in_one_line(_set_then_resolve, scheme1.EXPERIMENTS[experiment], assignments)
    if cfg is not None:
        assert cfg.resolved() == cfg and len(cfg.somatic_scale) == 4


# the estimation experiments, with a somatic scale given so that resolved() skips its 20 s trajectory
ESTIMATION = {k: dataclasses.replace(v, somatic_scale=v.resolved().somatic_scale)
              for k, v in scheme2.EXPERIMENTS.items() if k in ("estimation-cart", "estimation-arm")}


@settings(max_examples=400, **SETTINGS)
@given(st.sampled_from(sorted(ESTIMATION)), _field_values(scheme2.EstimationConfig))
def test_set_estimation_fields(experiment, assignments):
    count("set estimation")
    cfg = rejects_in_one_line(_set_then_resolve, ESTIMATION[experiment], assignments)
    if cfg is not None:
        assert cfg.resolved() == cfg


OPTIONS = [["verify", "--states"], ["verify", "--seed"], ["simulate", "--object", "alpha", "--seconds"],
           ["train", "gating-somatic", "--seeds"], ["train", "gating-somatic", "--seed"],
           ["train", "gating-somatic", "--sim-seconds"], ["eval", "run", "--test-seconds"], ["render", "run", "--fps"],
           ["render", "run", "--seconds"], ["render", "run", "--size"], ["sweep", "x", "--grid", "a=1", "--out", "o",
                                                                         "--workers"]]


@settings(max_examples=400, **SETTINGS)
@given(st.sampled_from(OPTIONS), st.one_of(number_text, any_text,
                                           st.tuples(st.integers(-5, 5000), st.integers(-5, 5000))
                                           .map(lambda wh: f"{wh[0]}x{wh[1]}")))
def test_numeric_options_and_size(option, value):
    count("options")
    if value.startswith("-") and value[1:2].isalpha():
        value = " " + value  # a value, not an option
    args = rejects_in_one_line(cli.build_parser().parse_args, [*option, value])
    if args is not None:
        dest = option[-1].lstrip("-").replace("-", "_")
        v = getattr(args, dest)
        if dest == "size":
            assert 16 <= v[0] <= 4096 and 16 <= v[1] <= 4096 and v[0] % 2 == v[1] % 2 == 0
        elif isinstance(v, float):
            assert math.isfinite(v) and v > 0
        else:
            assert isinstance(v, int) and v >= 0


def _mutations(doc):
    """A JSON document with one value somewhere replaced, or one key removed."""
    @st.composite
    def mutate(draw):
        d = json.loads(json.dumps(doc))
        node, path = d, []
        while isinstance(node, (dict, list)) and node and draw(st.booleans()):
            key = draw(st.sampled_from(sorted(node) if isinstance(node, dict) else range(len(node))))
            path.append((node, key))
            node = node[key]
        if not path:
            return draw(json_doc)
        parent, key = path[-1]
        if isinstance(parent, dict) and draw(st.booleans()):
            del parent[key]
        else:
            parent[key] = draw(json_doc)
        return d
    return mutate()


def _loads_or_refuses(tmp_path, name, data: bytes, reader):
    (tmp_path / name).write_bytes(data)
    return rejects_in_one_line(reader, tmp_path)


GATING_CONFIG = {"command": "train", **scheme1.config_to_json(scheme1.EXPERIMENTS["gating-somatic"].resolved())}
ESTIMATION_CONFIG = {"command": "train", **scheme2.config_to_json(ESTIMATION["estimation-arm"])}


@settings(max_examples=300, **SETTINGS)
@given(st.one_of(_mutations(GATING_CONFIG), _mutations(ESTIMATION_CONFIG), json_doc))
def test_config_json(tmp_path, doc):
    count("config.json")
    cfg = _loads_or_refuses(tmp_path, "config.json", json.dumps(doc).encode(), read_config)
    if cfg is not None:
        assert cfg["command"] in ("train", "eval", "simulate")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny complete gating run: its summary.json, seeds.json and checkpoint.pt to damage."""
    cfg = dataclasses.replace(scheme1.EXPERIMENTS["gating-somatic"], seeds=2, sim_seconds=4.0, test_seconds=2.0,
                              checkpoint_every=2.0, trace_seconds=1.0)
    out = tmp_path_factory.mktemp("trained") / "run"
    scheme1.train(cfg, out, quiet=True)  # no figures: training draws none
    return out


@settings(max_examples=250, **SETTINGS)
@given(st.data())
def test_summary_and_seeds_json(tmp_path, trained, data):
    count("summary.json, seeds.json")
    for name, reader in (("summary.json", folders.read_summary), ("seeds.json", folders.read_seeds)):
        doc = data.draw(st.one_of(_mutations(json.loads((trained / name).read_text())), json_doc))
        raw = data.draw(st.one_of(st.just(json.dumps(doc).encode()), st.binary(max_size=40)))
        if _loads_or_refuses(tmp_path, name, raw, reader) is not None:
            assert isinstance(json.loads(raw), dict)


def _checkpoint_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


@settings(max_examples=150, **SETTINGS)
@given(st.data())
def test_checkpoint(tmp_path, trained, data):
    """checkpoint.pt: random bytes, a real one cut short, any torch-saved structure, or a real one
    with a part replaced; read as resume reads it (loaded, its config parsed, the state restored)."""
    count("checkpoint.pt")
    real = (trained / "checkpoint.pt").read_bytes()
    kind = data.draw(st.sampled_from(["bytes", "cut", "structure", "mutated"]))
    if kind == "bytes":
        raw = data.draw(st.binary(max_size=200))
    elif kind == "cut":
        raw = real[:data.draw(st.integers(0, len(real) - 1))]
    elif kind == "structure":
        raw = _checkpoint_bytes(data.draw(json_doc))
    else:
        ckpt = torch.load(trained / "checkpoint.pt", weights_only=True)
        part = data.draw(st.sampled_from(["config", "sim", "recorder", "wall_seconds"]))
        sub = ckpt[part]
        if isinstance(sub, dict):
            key = data.draw(st.sampled_from(sorted(sub)))
            sub[key] = data.draw(st.one_of(json_doc, st.just(torch.zeros(3)), st.just(torch.zeros((2, 2, 2)))))
        elif part == "config":
            ckpt[part] = json.dumps(data.draw(_mutations(json.loads(sub))))
        else:
            ckpt[part] = data.draw(json_doc)
        raw = _checkpoint_bytes(ckpt)
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    for name in ("config.json", "seeds.json"):
        (run / name).write_bytes((trained / name).read_bytes())
    (run / "checkpoint.pt").write_bytes(raw)
    rejects_in_one_line(loop._resume_state, GATING_KIND, run)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """sweep.json of a real sweep (a complete cell and a failed one) to damage."""

    out = tmp_path_factory.mktemp("sweep") / "s"
    sweep.sweep(sweep.SweepSpec("gating-somatic", ("sigma=0.8,-1",), seeds=2, sim_seconds=4.0,
                                set=("test_seconds=2", "trace_seconds=1")), out, quiet=True)
    return json.loads((out / "sweep.json").read_text())


@settings(max_examples=200, **SETTINGS)
@given(st.data())
def test_sweep_json(tmp_path, swept, data):

    count("sweep.json")
    doc = data.draw(st.one_of(_mutations(swept), json_doc))
    folder = tmp_path / "s"
    folder.mkdir(exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(doc))
    if rejects_in_one_line(sweep.read_sweep, folder) is not None:  # a valid sweep.json renders
        assert report._sweep_section(folder, tmp_path)[0].startswith("## Sweep")


def test_enough_generated_cases():
    """At least 2000 generated cases in the default run (issue 13)."""
    assert sum(CASES.values()) >= 2000, CASES
