"""Train an SB3 agent on TowSlipOut-v0: ``agents.train`` (installed as ``tow-env-train``); see there."""

import sys

from agents.train import cli

if __name__ == "__main__":
    sys.exit(cli())
