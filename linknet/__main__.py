import sys

from linknet.interface.cli import main

sys.exit(main())
