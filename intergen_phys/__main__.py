"""``python -m intergen_phys``: the same CLI as the ``intergen-phys`` console script."""

from intergen_phys.cli import main

raise SystemExit(main())
