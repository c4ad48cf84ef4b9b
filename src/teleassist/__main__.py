"""`python -m teleassist` is the `teleassist` command (the supervisor starts children this way)."""

import sys

from teleassist.cli import main

sys.exit(main())
