"""manip: Gomi & Kawato (1993), modular networks that learn to recognise and control
manipulated objects by feedback-error-learning, reproduced on MuJoCo physics."""
__version__ = "0.1.0"

from .errors import InputError  # noqa: E402
from .payloads import OBJECT_SETS, OBJECTS, Payload, named_object, object_set, parse_object  # noqa: E402
from .plant import Plant  # noqa: E402
from .twolink import psi, psi_printed  # noqa: E402

__all__ = ["InputError", "OBJECTS", "OBJECT_SETS", "Payload", "Plant", "named_object", "object_set",
           "parse_object", "psi", "psi_printed"]
