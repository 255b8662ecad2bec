"""``--solver fatrop`` (issue 10): the same NLP in stage order, solved by fatrop.

Agreement between solvers in the manner of rockit's tests: fatrop and IPOPT solve one NLP, so
they must reach the same optimum; and the cases fatrop cannot take are refused with a message.
"""

import json

import numpy as np
import pytest

from mintime.cli import main
from ocp.errors import InputError
from mintime.events.run import make_problem, run
from ocp.fatrop import StageNLP
from ocp.solve import Solver
from ocp.transcription import Transcription
from tracks.events import acceleration, get_event
from vehicle.model import build_spatial, load

FSG = "/work/shared/data/tracks/fssim/FSG.yaml"


@pytest.fixture(scope="module")
def transcription():
    """The acceleration run at 12 intervals (coarse: fatrop's expanded NLP is built in ~2 s)."""
    spec = load()
    return Transcription(make_problem(acceleration(), spec, build_spatial(spec), 12))


@pytest.mark.slow
def test_fatrop_and_ipopt_reach_the_same_optimum(transcription):
    """Both converge to tol 1e-8 on the same NLP from the same guess: the objective agrees to
    1e-7 relative and the speed trace to 1e-4 m/s (the solvers' tolerances, with margin), and
    fatrop's multipliers, mapped back to the transcription's order, satisfy IPOPT's sign
    convention (the same duals to 1e-3 of their largest).  fatrop needs the gap rows of the
    transcription without the shared end state: it builds that one itself, so IPOPT solves
    the same here."""
    a = Solver(Transcription(transcription.problem, shared_end=False)).solve()
    b = Solver(transcription, solver="fatrop").solve()   # keeps the gap rows itself
    assert a.stats["success"] and b.stats["success"]
    assert b.stats["objective"] == pytest.approx(a.stats["objective"], rel=1e-7)
    np.testing.assert_allclose(b.channels["v_x"], a.channels["v_x"], atol=1e-4)
    la, lb = a.warm["lam_g"], b.warm["lam_g"]
    assert np.max(np.abs(lb - la)) < 1e-3 * np.max(np.abs(la))


def test_fatrop_refuses_a_closed_lap(monkeypatch):
    """A closed lap's periodicity couples the last stage to the first: refused before any
    build (the model builder is replaced by one that fails), naming the way out; and by
    ``StageNLP`` itself, for a caller of ``ocp`` that skips ``run``."""
    import mintime.events.run as runner

    def no_build(*args, **kwargs):
        raise AssertionError("the model was built before the refusal")
    with monkeypatch.context() as mp:
        mp.setattr(runner, "build_spatial", no_build)
        with pytest.raises(InputError, match=r"--solver fatrop solves open events .* 'FSG' "
                                             r"is a closed lap.* use --solver ipopt"):
            run(get_event(FSG), load(), solver="fatrop")
    spec = load()
    closed = Transcription(make_problem(get_event(FSG), spec, build_spatial(spec), 20))
    with pytest.raises(InputError, match=r"a closed lap couples its end to its start"):
        StageNLP(closed, {})


def test_unknown_solver_is_refused():
    with pytest.raises(InputError, match=r"--solver 'snopt' is unknown; give one of ipopt, "
                                         r"fatrop"):
        run(acceleration(), load(), solver="snopt")


def test_cli_solver_and_max_time_reach_the_solve(tmp_path, monkeypatch, capsys):
    """``mintime solve --solver S --max-time T`` hands both to the solve (``--max-time`` was
    parsed and then dropped before), and summary.json records the solver."""
    import mintime.events.run as runner
    seen = {}
    real = runner.run

    def spy(*args, **kwargs):
        seen.update(kwargs)
        return real(*args, **kwargs)
    monkeypatch.setattr(runner, "run", spy)
    out = tmp_path / "acc"
    assert main(["solve", "acceleration", "--intervals", "12", "--solver", "fatrop",
                 "--max-time", "300", "--quiet", "--out", str(out)]) == 0
    assert seen["solver"] == "fatrop" and seen["max_time"] == 300.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "fatrop" and summary["solver_status"] == "Solve_Succeeded"
    assert "solve time (fatrop)" in capsys.readouterr().out
