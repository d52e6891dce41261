"""Section 6's verdicts (manip.claims) on hand-made measurements."""
import math

from manip.study import claims


def _q(m):
    return {"median": m, "q25": m, "q75": m}


def _study(rates, gains1, gain2):
    rows = [{"scheme": 1, "objects": n, "success_rate": r, "gain": _q(g), "picks_one": 0.0}
            for n, r, g in zip((3, 6, 9), rates, gains1)]
    rows += [{"scheme": 2, "objects": n, "gain": _q(gain2)} for n in (3, 6, 9, None)]
    return {"test_objects": {"u20": {}}, "rows": rows}


def test_63_verdicts():
    assert claims.row_63(_study((1.0, 0.5, 0.0), (9, 6, 3), 40))[1] == "held"
    assert claims.row_63(_study((1.0, 0.1, 0.0), (4, 6, 9), 40))[1].startswith("partly held: the gating network")
    assert claims.row_63(_study((1.0, 1.0, 1.0), (9, 6, 3), 40))[1].startswith("partly held: its tracking gain")
    assert claims.row_63(_study((1.0, 0.1, 0.0), (4, 6, 9), 5))[1] == "did not hold"  # no better than gating
    text = claims.row_63(_study((1.0, 0.0625, 0.0), (4.3, 6.5, 9.7), 45))[0]
    assert "6 objects: gating network recognises them in 6% of seeds, gain 6.5×" in text and "ranges 45×" in text


def test_62_ratio_is_paired_by_seed_and_infinite_where_fel_never_gets_there():
    fel = {"per_seed": [{"time_to_criterion": t} for t in (600.0, None, 300.0, 100.0)]}
    exact = {"per_seed": [{"time_to_criterion": t} for t in (200.0, 100.0, None, 100.0)]}
    m = claims.ratio_62(fel, exact)
    assert m["seeds"] == 4 and (m["ratio"]["q25"], m["ratio"]["median"]) == (1.0, 3.0)  # [1, 3, inf]: seed 3 dropped
    fel["per_seed"][3]["time_to_criterion"] = None  # now [3, inf, inf]: the median is never (None)
    assert claims.ratio_62(fel, exact)["ratio"]["median"] is None
    assert math.isclose(m["fel"]["median"], 300.0)  # [100, 300, 600, inf], the lower middle
