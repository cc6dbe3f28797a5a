import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

requires_yade = pytest.mark.skipif(shutil.which("yade") is None, reason="YADE is not installed (run make setup)")
