import sys

from platvib.cli import main

sys.exit(main())
