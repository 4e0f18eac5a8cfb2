"""The claims evaluation on synthetic per-seed metrics: verdicts, margins, seed shares, tables."""
import json
import math

import pytest

from orchestration.metrics import claims
from orchestration.metrics.claims import AtLeast, Below, Claim, Less


def flat(**runs):
    """run -> list of per-seed dicts from run=[values of key 'k'] (one key, 'k')."""
    return {r: [{"k": v} for v in vals] for r, vals in runs.items()}


def one(claim, data):
    return claims.evaluate(data, [claim])[0]


def test_a_claim_that_holds_and_one_that_does_not():
    c = Claim("T1", "test", "a has less k than b", "k: a < b", (Less("k", "a", "b"),))
    r = one(c, flat(a=[1.0] * 10, b=[2.0] * 10))
    assert r["verdict"] == "holds" and r["checks"][0]["share"] == 1.0
    assert r["checks"][0]["sides"]["a"]["mean"] == 1.0
    r = one(c, flat(a=[2.0] * 10, b=[1.0] * 10))
    assert r["verdict"] == "does not hold" and r["checks"][0]["share"] == 0.0


def test_differences_within_the_margins_are_no_difference():
    c = Claim("T2", "test", "", "", (Less("k", "a", "b"),))
    # 3 % better is within the 5 % relative margin
    assert one(c, flat(a=[0.97] * 4, b=[1.0] * 4))["verdict"] == "does not hold"
    # 0.05 mm better on 1 mm values is within the 0.1 mm resolution of metres
    assert one(c, flat(a=[0.00095] * 4, b=[0.001] * 4))["checks"][0]["share"] == 0.0
    assert one(c, flat(a=[0.0008] * 4, b=[0.001] * 4))["verdict"] == "holds"


def test_seed_shares_give_holds_mixed_fails():
    c = Claim("T3", "test", "", "", (Less("k", "a", "b"),))
    b = [1.0] * 10
    for n_good, verdict in ((10, "holds"), (8, "holds"), (7, "mixed"), (5, "mixed"),
                            (4, "fails")):
        a = [0.5] * n_good + [1.5] * (10 - n_good)
        r = one(c, flat(a=a, b=b))
        assert r["checks"][0]["verdict"] == verdict, n_good
    assert one(c, flat(a=[0.5] * 6 + [1.5] * 4, b=b))["verdict"] == "partly"


def test_two_checks_one_holding_is_partly_and_thresholds_use_magnitudes():
    c = Claim("T4", "test", "", "", (AtLeast("k", "a", 0.02), Below("k", "b", 0.004)))
    r = one(c, flat(a=[-0.03] * 5, b=[0.001] * 5))
    assert r["verdict"] == "holds"                    # |-0.03| >= 0.02
    r = one(c, flat(a=[0.002] * 5, b=[0.001] * 5))
    assert [ch["verdict"] for ch in r["checks"]] == ["fails", "holds"]
    assert r["verdict"] == "partly"


def test_missing_runs_and_nan_seeds():
    c = Claim("T5", "test", "", "", (Less("k", "a", "zzz"),))
    r = one(c, flat(a=[1.0]))
    assert r["verdict"] == "no data" and "zzz" in r["checks"][0]["error"]
    c = Claim("T6", "test", "", "", (Less("k", "a", "b"),))
    r = one(c, flat(a=[1.0, math.nan, 1.0], b=[2.0, 2.0, 2.0]))
    assert r["checks"][0]["per_seed"] == [True, None, True] and r["verdict"] == "holds"


def test_every_shipped_claim_names_runs_of_the_manifest():
    from orchestration.paper.manifest import load_manifest
    assert claims.runs_needed() <= set(load_manifest().runs)
    ids = [c.id for c in claims.CLAIMS]
    assert len(ids) == len(set(ids))


def test_markdown_and_json_tables():
    c = Claim("T7", "Sec. 5", "ABSC worse than BSC", "k: bsc_do < absc_do",
              (Less("k", "bsc_do", "absc_do"),))
    res = claims.evaluate(flat(bsc_do=[0.001, 0.0012], absc_do=[0.003, 0.0031]), [c])
    md = claims.claims_markdown(res, {"bsc_do": "ESO+BSC+DO", "absc_do": "ESO+ABSC+DO"})
    assert "**holds**" in md and "ESO+ABSC+DO 3.05 ± 0.071 mm" in md
    assert "ESO+BSC+DO 1.1 ± 0.14 mm" in md and "absc_do" not in md.split("|")[-3]
    doc = json.loads(claims.claims_json(claims.evaluate(flat(bsc_do=[math.nan],
                                                             absc_do=[1.0]), [c])))
    assert doc["claims"][0]["checks"][0]["share"] is None
    assert doc["rules"]["hold_share"] == pytest.approx(claims.HOLD_SHARE)
