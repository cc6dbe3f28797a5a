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
