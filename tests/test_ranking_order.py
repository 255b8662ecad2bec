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
