"""Rules a facilitator can follow: the best decision tree of each depth over what a facilitator
knows in a round (:mod:`.cells`), found by branch and bound with exact evaluation and proven
where the search ends (:mod:`.search`), scored against the optimum (:mod:`.report`); rules as
text, files and figures (:mod:`.rule`, :mod:`.rulefile`, :mod:`.figure`); why the optimum acts
as it does in a state (:mod:`.why`)."""
