import sys

from safety_monitor.cli import main

if __name__ == "__main__":  # worker processes (spawn) import this module again
    sys.exit(main())
