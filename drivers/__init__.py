"""Real device backends, each implementing one ``hal.interfaces`` contract."""
