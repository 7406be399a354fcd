"""What every command writes: text tables (:mod:`.tables`), JSON (:mod:`.jsonout`), output files
checked before any work and written atomically (:mod:`.files`), figures with matplotlib loaded
lazily (:mod:`.figures`), and the progress bar (:mod:`.progress`)."""
