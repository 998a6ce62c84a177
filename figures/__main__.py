"""``python -m symse3.figures [--out OUT] [--only STEP ...]``: as ``symse3 reproduce``."""

import sys

from symse3.cli import main

sys.exit(main(["reproduce", *sys.argv[1:]]))
