"""Data in: session logs (:mod:`.log`) checked against a model's rules, simulated logs
(:mod:`.simulated`), a model fitted to a log (:mod:`.fit`), and how many sessions a study
needs (:mod:`.sample_size`)."""
