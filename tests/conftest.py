import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# Tests that drive real YADE. They are not skipped when YADE is missing (`make test` installs it):
# a missing simulator must fail the suite, not hide it. `make test-fast` deselects them.
requires_yade = pytest.mark.yade


@pytest.fixture(autouse=True)
def _own_run_catalogue(tmp_path_factory, monkeypatch):
    """Each test records its runs in a catalogue of its own (seeddem.runs.catalogue), never in the shared
    results/catalogue.sqlite, so test studies (some with hand-made results) never reach real studies."""
    if not os.environ.get("SEEDDEM_CATALOGUE"):
        monkeypatch.setenv("SEEDDEM_CATALOGUE", str(tmp_path_factory.mktemp("catalogue") / "catalogue.sqlite"))


def pytest_collection_modifyitems(config, items):
    """Modules with slow real-YADE tests first, then the other YADE modules, then the analysis ones.
    `make test` runs one module per worker (pytest-xdist, --dist loadfile): starting the longest modules
    first keeps one of them from running alone at the end while the other core idles."""
    rank = {}
    for item in items:
        r = 0 if item.get_closest_marker("slow") else (1 if item.get_closest_marker("yade") else 2)
        rank[item.module] = min(r, rank.get(item.module, 2))
    items.sort(key=lambda item: rank[item.module])  # stable: each module keeps its own order
