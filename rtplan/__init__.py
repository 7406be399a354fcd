"""rtplan: exact planning and model checking for robot-assisted reminiscence therapy.

Data flows one way: a model file is loaded and validated into a :class:`PwdModel`
(:mod:`rtplan.model`), compiled into an :class:`EpisodicModel` or :class:`StationaryModel`
(:mod:`rtplan.pwd.forms`), and solved by the engine (:mod:`rtplan.mdp`) or evaluated
(:mod:`rtplan.pwd.evaluate`).
"""

__version__ = "0.2.0"

from .mdp.errors import ModelError, OptionError
from .model import PwdModel, load_model
from .pwd.forms import (
                      CompiledModel,
                      EpisodicModel,
                      StationaryModel,
                      compile_episodic,
                      compile_model,
                      compile_stationary,
)

__all__ = ["CompiledModel", "EpisodicModel", "ModelError", "OptionError", "PwdModel",
           "StationaryModel", "__version__", "compile_episodic", "compile_model",
           "compile_stationary", "load_model"]
