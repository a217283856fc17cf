import sys

from bimapper.cli.app import main

sys.exit(main())
