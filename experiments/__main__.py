import sys

from binpick.experiments.cli import main

sys.exit(main())
