"""The ``dexplan`` command line (the only part of dexplan that prints)."""
