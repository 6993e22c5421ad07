"""The handoff tests share the synthetic takes and BVH checks of the tests folder above."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
