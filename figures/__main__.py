"""``python -m symse3.figures [--out OUT] [--only STEP ...]``: as ``symse3 reproduce``."""

import sys

from symse3.cli import main

if __name__ == "__main__":   # the usual guard of a module that is run as a script
    sys.exit(main(["reproduce", *sys.argv[1:]]))
