"""Where the tests find the checkout, ../shared and the shared data (conftest checks ../shared)."""
import os

TESTS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(TESTS)
SHARED = os.path.join(os.path.dirname(ROOT), "shared")
SCENES = os.path.join(SHARED, "scenes")
DATA = os.path.join(SHARED, "data")
REFERENCE = os.path.join(SHARED, "reference")
