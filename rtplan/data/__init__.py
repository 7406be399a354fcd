"""Data in: session logs (:mod:`.log`), checked against a model's rules."""
