import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# Tests that drive real YADE. They are not skipped when YADE is missing (`make test` installs it):
# a missing simulator must fail the suite, not hide it. `make test-fast` deselects them.
requires_yade = pytest.mark.yade
