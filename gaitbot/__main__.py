import sys

from gaitbot.cli import main

sys.exit(main())
