"""An explicit model as JSON: the arrays themselves, for tools that read neither DRN nor PRISM.

``{"kind", "n_states", "initial", "row_start", "row_action", "action_names", "indptr",
"indices", "data", "labels": {name: [states]}, "rewards": {name: {"state": [...] | null,
"choice": [...] | null}}}`` in the layout of :class:`rtplan.mdp.core.MDP`.
"""

from __future__ import annotations

import numpy as np

from ..explicit import ExplicitModel


def to_json(model: ExplicitModel) -> dict:
    """The model's arrays, by name (see the module docstring)."""
    mdp = model.mdp
    return {
        "kind": model.kind, "source": model.source, "n_states": mdp.n_states,
        "initial": mdp.initial, "row_start": mdp.row_start, "row_action": mdp.row_action,
        "action_names": list(mdp.action_names), "indptr": mdp.indptr, "indices": mdp.indices,
        "data": mdp.data,
        "labels": {name: np.flatnonzero(mask) for name, mask in mdp.labels.items()},
        "rewards": {name: {"state": r.state, "choice": r.choice}
                    for name, r in model.rewards.items()},
    }
