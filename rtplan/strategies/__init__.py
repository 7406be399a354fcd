"""Every strategy a user can name for a PwD model: ``optimal``, ``random``, ``clinician-rule``
or a strategy file (:mod:`.named`), tables of actions as rows of a compiled model and the
clinician rule (:mod:`.rows`), and strategies as JSON files (:mod:`.files`)."""
