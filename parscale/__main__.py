"""python -m parscale: see parscale.cli."""
from parscale.cli import main

raise SystemExit(main())
