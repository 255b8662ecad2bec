"""The ranking after the refits (:func:`mintime.fit.ranking.order_by_refits`).

Checked against the rule as stated in doc/correlate.md: converged refits first by their chi^2
drop, then the others in their score order, ranks renumbered 1..n; nothing else changed.
"""

from mintime.fit.ranking import order_by_refits


def _row(name, statistic, drop=None, converged=True):
    r = {"name": name, "statistic": statistic}
    if drop is not None:
        r["refit"] = {"converged": converged, "chi2_drop": drop}
    return r


def test_refits_order_the_top_and_the_rest_keep_their_score_order():
    rows = [_row("driveline_inertia", 86.1, 70.5), _row("brake_balance", 85.2, 75.5),
            _row("load_sensitivity", 65.9), _row("friction_x", 62.9, 80.0, converged=False),
            _row("drag", 3.0)]
    before = {r["name"]: dict(r) for r in rows}
    order_by_refits(rows)
    assert [r["name"] for r in rows] == ["brake_balance", "driveline_inertia",
                                         "load_sensitivity", "friction_x", "drag"]
    assert [r["rank"] for r in rows] == [1, 2, 3, 4, 5]
    for r in rows:
        assert {k: v for k, v in r.items() if k != "rank"} == before[r["name"]]


def test_without_refits_the_score_order_stays():
    rows = [_row("a", 9.0), _row("b", 5.0), _row("c", 1.0)]
    order_by_refits(rows)
    assert [r["name"] for r in rows] == ["a", "b", "c"] and rows[0]["rank"] == 1


def test_candidates_are_refitted_while_their_statistic_promises_more(monkeypatch):
    """The rule of ``_refit_while_promising``: below the top ones, a candidate is refitted when
    its statistic exceeds both the critical value and the best refit's drop so far (at most
    EXTRA_REFITS); one under the critical value never, and none once a refit explains more."""
    from mintime.fit import ranking
    drops = {"steering_compliance": 40.0, "link_compliance": 30.0, "camber_gain_rear": 20.0}
    done = []

    def fake_refit(refitter, base, cand, critical, also=(), row=None):
        done.append(row["name"])
        return {"converged": True, "chi2_drop": drops[row["name"]]}
    monkeypatch.setattr(ranking, "refit", fake_refit)

    def row(name, stat, drop=None):
        r = {"name": name, "parameter": name, "statistic": stat, "statistic_robust": stat,
             "critical": 11.5}
        if drop is not None:
            r["refit"] = {"converged": True, "chi2_drop": drop}
        return r
    rows = [row("brake_balance", 70.2, drop=1.3), row("steering_compliance", 46.2),
            row("link_compliance", 42.0), row("camber_gain_rear", 35.2), row("drag", 9.0)]
    cands = {r["parameter"]: None for r in rows}
    ranking._refit_while_promising(rows, 1, None, None, cands)
    # 46.2 > 1.3: refitted (40); 42.0 > 40: refitted (30 < 40); 35.2 < 40: not; 9 < 11.5: not
    assert done == ["steering_compliance", "link_compliance"]
    ranking.order_by_refits(rows)
    assert [r["name"] for r in rows[:3]] == ["steering_compliance", "link_compliance",
                                             "brake_balance"]
