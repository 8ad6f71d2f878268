"""Real-browser tests of the explorer page (run by ``make test-browser``; see conftest.py)."""
