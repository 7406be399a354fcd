"""PRISM programs in: parsed (:mod:`.parser`), resolved (:mod:`.resolve`) and built by
compiled exploration (:mod:`.build`); properties over their variables (:mod:`.properties`)."""
