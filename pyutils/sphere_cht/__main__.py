"""``python -m pyutils.sphere_cht DIR [--reynolds ...] [--run [-np N]]``."""
from pyutils.sphere_cht.cli import main

raise SystemExit(main())
