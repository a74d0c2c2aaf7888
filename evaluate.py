"""Score controllers on held-out test roads: ``agents.evaluate`` (installed as ``tow-env-evaluate``); see there."""

import sys

from agents.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
