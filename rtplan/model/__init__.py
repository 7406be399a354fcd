"""The PwD domain as data: the state space, :class:`PwdModel` and its settings, the model-file
reader and writer, the parametric families, Section 2 as predicates and the paper's reported
strategy. The bundled model files ship in ``bundled/`` as package data."""

from .pwd_model import CHOICE_OUTCOMES, ChoiceOutcome, EpisodeSettings, Posterior, PwdModel
from .reader import bundled_models, load_model, resolve_model
from .space import CANONICAL, RESET, PwdState, factors, is_bad
from .writer import to_explicit_toml

__all__ = ["CANONICAL", "CHOICE_OUTCOMES", "RESET", "ChoiceOutcome", "EpisodeSettings",
           "Posterior", "PwdModel", "PwdState", "bundled_models", "factors", "is_bad", "load_model",
           "resolve_model", "to_explicit_toml"]
