import sys
from pathlib import Path

# broken_cases.py is a table shared by the tests here
sys.path.insert(0, str(Path(__file__).resolve().parent))
