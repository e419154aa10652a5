"""Hardware bridge: maps the run-time controller onto a physical rig (see issue tracker)."""
