"""``python -m rover_fw`` is the ``rover-fw`` command."""

from rover_fw.cli import main

raise SystemExit(main())
