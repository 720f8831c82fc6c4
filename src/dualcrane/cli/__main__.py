import sys

from dualcrane.cli.main import main

sys.exit(main())
