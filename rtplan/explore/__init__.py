"""``rtplan explore``: a local web page over one model, re-solved exactly on every change — a
JSON API over the library (:mod:`.api`), its server (:mod:`.server`, the extra ``[web]``) and a
static page (``static/``)."""
