"""rtplan: exact planning and model checking for robot-assisted reminiscence therapy.

Data flows one way: a model file is loaded and validated into a :class:`PwdModel`
(:mod:`rtplan.model`), compiled into an :class:`EpisodicModel` or :class:`StationaryModel`
(:mod:`rtplan.compile`), and solved by the engine (:mod:`rtplan.mdp`) or evaluated
(:mod:`rtplan.evaluate`).
"""

__version__ = "0.2.0"

from .compile import (
                      CompiledModel,
                      EpisodicModel,
                      StationaryModel,
                      compile_episodic,
                      compile_model,
                      compile_stationary,
)
from .errors import ModelError, OptionError
from .model import PwdModel, load_model

__all__ = ["CompiledModel", "EpisodicModel", "ModelError", "OptionError", "PwdModel",
           "StationaryModel", "__version__", "compile_episodic", "compile_model",
           "compile_stationary", "load_model"]
