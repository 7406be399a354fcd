"""Noisy perception: the session of a robot that perceives the PwD through classifiers that
are wrong some of the time (:mod:`.product`), the exact value of a strategy that acts on what
it perceives, and bounds on the best such strategy (:mod:`.bounds`)."""
