"""manip: Gomi & Kawato (1993), modular networks that learn to recognise and control
manipulated objects by feedback-error-learning, reproduced on MuJoCo physics.

The subpackages, each importing only those before it: physics (plants, payloads, Psi,
trajectories, sensors), runs (run folders and the training loop), scheme1 (gating network over
experts); estimators (the ladder's rungs, their evidence, the bound), integrated (Section 7's
look), learned_psi (learned Psi experts), scheme2 (Section 5's estimation network and loop),
ladder (the ladder's rows, the external-estimator protocol), show (figures and videos from run
folders), envs (Gymnasium environments over the plants, registered here as manip/PayloadArm-v0
and manip/PayloadCart-v0; it sits above show, whose scene it renders), study (experiments,
sweeps, claims, report, reproduce), bench (manip bench); the command line (cli) on top. paper
holds the paper's numbers and words, errors the input error, vmath the kernels' SIMD exp, tanh and
logistic function, jit a kernel's first call (compiled by one process at a time). docs/architecture.md has the map."""
__version__ = "0.1.0"

from .envs.registration import register_envs  # noqa: E402
from .errors import InputError  # noqa: E402
from .physics.payloads import OBJECT_SETS, OBJECTS, Payload, named_object, object_set, parse_object  # noqa: E402
from .physics.plant import Plant  # noqa: E402
from .physics.twolink import psi, psi_printed  # noqa: E402

register_envs()  # gymnasium.make("manip/PayloadArm-v0"): the entry points load only when made

__all__ = ["InputError", "OBJECTS", "OBJECT_SETS", "Payload", "Plant", "named_object", "object_set",
           "parse_object", "psi", "psi_printed"]
