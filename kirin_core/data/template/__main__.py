"""``python -m kirin_core.data.template [--out PATH] [--overwrite]``: build the shipped template."""
from .cli import main

raise SystemExit(main())
