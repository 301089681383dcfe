import sys

from safety_monitor.cli import main

sys.exit(main())
