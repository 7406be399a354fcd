"""Models in and out of rtplan: Storm's explicit DRN format (:mod:`.drn`) and plain JSON arrays
(:mod:`.jsonio`)."""
