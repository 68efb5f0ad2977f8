from pathlib import Path
import sys

# The tests import the shared structures helper next to them.
sys.path.insert(0, str(Path(__file__).resolve().parent))
