"""Train a controller for the ULTRA Spine: `python train.py [--config configs/train/<name>.yaml] ...`.

The work lives in agents/train.py.
"""

import sys

from agents.train import main

if __name__ == "__main__":
    sys.exit(main())
