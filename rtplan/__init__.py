"""rtplan: exact planning and model checking for robot-assisted reminiscence therapy.

Data flows one way: a model file is loaded and validated into a :class:`PwdModel`
(:mod:`rtplan.model`), compiled into an :class:`AugmentedMDP` (:mod:`rtplan.compile`), and
solved (:mod:`rtplan.solve`) or evaluated (:mod:`rtplan.evaluate`).
"""

__version__ = "0.1.0"

from .compile import AugmentedMDP, compile_model
from .errors import ModelError
from .model import PwdModel, load_model

__all__ = ["AugmentedMDP", "ModelError", "PwdModel", "compile_model", "load_model", "__version__"]
