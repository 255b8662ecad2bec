"""Every notebook in notebooks/ runs from top to bottom without an error (nbclient).

A notebook whose metadata says ``"mintime": {"long": true}`` (minutes on 2 cores) is marked
``long``: it runs with ``pytest -m long`` or ``MINTIME_LONG=1``, as the
long tests do, not in the default (CI) run.
"""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

XDIST_SPLIT = True   # a parallel run spreads these tests over its workers (tests/conftest.py)

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


def _long(path: Path) -> bool:
    return bool(nbformat.read(path, as_version=4).metadata.get("mintime", {}).get("long"))


PARAMS = [pytest.param(p, id=p.name, marks=[pytest.mark.slow] +
                       ([pytest.mark.long] if _long(p) else [])) for p in NOTEBOOKS]


@pytest.mark.parametrize("path", PARAMS)
def test_notebook_runs(path):
    """Execute the notebook in a fresh kernel; any cell error fails the test."""
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=1200, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
