import sys

from tilenode.cli import main

sys.exit(main())
