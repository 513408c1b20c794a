import sys

from linknet.cli import main

sys.exit(main())
