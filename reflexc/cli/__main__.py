"""`python -m reflexc.cli`: the `reflexc` command."""

import sys

from reflexc.cli.main import main

sys.exit(main())
