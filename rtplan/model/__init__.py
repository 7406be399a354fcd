"""The PwD domain as data: the state space and its rules, :class:`PwdModel` and its settings,
the model-file reader and writer, the parametric families, Section 2 as predicates and the
paper's reported strategy. The bundled model files ship in ``bundled/`` as package data."""

from .pwd_model import CHOICE_OUTCOMES, ChoiceOutcome, EpisodeSettings, Posterior, PwdModel
from .reader import bundled_models, load_model, resolve_model
from .space import PAPER_FACTORS, Factor, Space, State, index_form, paper_factors
from .writer import to_explicit_toml

__all__ = ["CHOICE_OUTCOMES", "PAPER_FACTORS", "ChoiceOutcome", "EpisodeSettings", "Factor",
           "Posterior", "PwdModel", "Space", "State", "bundled_models", "index_form",
           "load_model", "paper_factors", "resolve_model", "to_explicit_toml"]
