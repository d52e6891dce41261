"""Manipulated objects: validated (M, B, K) payloads, optionally with shape, and the paper's object sets.

Units: M mass [kg], B viscosity [N s/m], K stiffness [N/m]; shape (issue 31): cx, cy [m] the object's
centre of mass in the hand's frame (the frame of link 2 at the tip, x along link 2), I_com [kg m^2] its
rotational inertia about its own centre of mass (the axis normal to the plane). A point mass has
cx = cy = I_com = 0.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Payload:
    """One coupled/manipulated object, ``M x'' + B x' + K x = u`` (Fig. 2, eqn 10).

    ``cue`` is the index of the 3x3 visual cue shown on the retina for this object
    (Section 4.2; objects with the same cue look alike), or None where no cue is defined.
    ``cx``, ``cy``, ``I_com`` give the object a shape (issue 31); all 0 is a point mass at the tip,
    exactly the object of the paper.
    """

    name: str
    M: float  # mass [kg], > 0
    B: float  # viscosity [N s/m], >= 0
    K: float  # stiffness [N/m], >= 0
    cue: int | None = None
    cx: float = 0.0     # centre of mass along link 2, in the hand's frame at the tip [m], finite
    cy: float = 0.0     # centre of mass across link 2 (counter-clockwise side) [m], finite
    I_com: float = 0.0  # rotational inertia about the centre of mass, normal to the plane [kg m^2], >= 0

    def __post_init__(self):
        name = self.name
        if not isinstance(name, str) or not name or name != name.strip() or len(name) > MAX_NAME or \
                not name.isprintable() or any(c in name for c in FORBIDDEN):
            raise InputError(f"object name {str(name)[:MAX_NAME]!r}: expected 1 to {MAX_NAME} printable characters, "
                             f"no surrounding spaces, none of {' '.join(FORBIDDEN)}")
        for field, low, strict in (("M", 0.0, True), ("B", 0.0, False), ("K", 0.0, False),
                                   ("cx", -math.inf, False), ("cy", -math.inf, False), ("I_com", 0.0, False)):
            v = getattr(self, field)
            if not isinstance(v, numbers.Real) or isinstance(v, bool):
                raise InputError(f"object {name}: {field}={str(v)[:40]!r} is not a number")
            try:
                v = float(v)
            except (OverflowError, ValueError):
                v = math.inf
            if not math.isfinite(v) or (v <= low if strict else v < low):
                want = "finite and > 0" if strict else "finite" if low == -math.inf else "finite and >= 0"
                raise InputError(f"object {name}: {field}={v!r}, expected {want}")
            object.__setattr__(self, field, v + 0.0 if field in SHAPE else v)  # + 0.0: no -0.0 in a shape
        if self.cue is not None and (not isinstance(self.cue, numbers.Integral) or isinstance(self.cue, bool)
                                     or self.cue < 0):
            raise InputError(f"object {name}: cue={str(self.cue)[:40]!r}, expected None or an integer >= 0")
        if self.cue is not None:
            object.__setattr__(self, "cue", int(self.cue))

    @property
    def params(self) -> tuple[float, float, float]:
        """(M [kg], B [N s/m], K [N/m])."""
        return (self.M, self.B, self.K)

    @property
    def shape(self) -> tuple[float, float, float]:
        """(cx [m], cy [m], I_com [kg m^2]); (0, 0, 0) for a point mass."""
        return (self.cx, self.cy, self.I_com)

    @property
    def has_shape(self) -> bool:
        """True unless the object is a point mass at the tip (cx = cy = I_com = 0)."""
        return self.shape != (0.0, 0.0, 0.0)

    @property
    def row(self) -> tuple[float, ...]:
        """(M, B, K), or (M, B, K, cx, cy, I_com) for an object with shape: the row `of_row` reads."""
        return self.params + self.shape if self.has_shape else self.params

    @property
    def I(self) -> float:  # noqa: E743 (the paper's and the issue's symbol)
        """Inertia about the hand's axis (the tip), parallel-axis theorem: I_com + M (cx^2 + cy^2) [kg m^2]."""
        return self.I_com + self.M * (self.cx**2 + self.cy**2)

    @property
    def gyration(self) -> float:
        """Radius of gyration about the centre of mass, sqrt(I_com / M) [m]."""
        return math.sqrt(self.I_com / self.M)

    @property
    def rigid_params(self) -> tuple[float, float, float, float, float, float]:
        """The six parameters the rigid payload's torque is linear in (RIGID_PARAMS):
        (M [kg], M cx [kg m], M cy [kg m], I [kg m^2] about the hand's axis, B [N s/m], K [N/m])."""
        return (self.M, self.M * self.cx, self.M * self.cy, self.I, self.B, self.K)

    def record(self) -> dict:
        """Every field by name as dataclasses.asdict gives it (config.json's form), the shape only when it is
        non-zero, so that a point mass's record stays what it was; ``Payload(**record)`` rebuilds the object."""
        d = {"name": self.name, "M": self.M, "B": self.B, "K": self.K, "cue": self.cue}
        return {**d, "cx": self.cx, "cy": self.cy, "I_com": self.I_com} if self.has_shape else d

    @classmethod
    def of_row(cls, name: str, row, cue: int | None = None) -> "Payload":
        """The Payload of a row (M, B, K) or, with shape, (M, B, K, cx, cy, I_com)."""
        row = [float(v) for v in row]
        if len(row) not in (3, 6):
            raise InputError(f"object {name}: expected M, B, K or M, B, K, cx, cy, I_com, got {len(row)} numbers")
        return cls(name, row[0], row[1], row[2], cue, **dict(zip(SHAPE, row[3:])))

    def as_dict(self) -> dict:
        """M, B, K, and cx, cy, I_com only for an object with shape (a point mass's dict is as before)."""
        d = {"M": self.M, "B": self.B, "K": self.K}
        return {**d, "cx": self.cx, "cy": self.cy, "I_com": self.I_com} if self.has_shape else d


MAX_NAME = 64
FORBIDDEN = ("=", ",", "$", "\\")  # the --object syntax; mathtext in the figures' legends
SHAPE = ("cx", "cy", "I_com")
RIGID_PARAMS = ("M", "Mcx", "Mcy", "I", "B", "K")  # the linear parameters of a rigid payload, in Payload.rigid_params

# Issue 31's training ranges of a shape: the centre of mass within +-0.08 m on each axis of the hand's
# frame [m], the radius of gyration sqrt(I_com / M) within 0-0.10 m (so I_com <= M 0.01 m^2).
COM_RANGE = (-0.08, 0.08)
GYRATION_RANGE = (0.0, 0.10)


def in_shape_range(payload: Payload) -> bool:
    """Whether the shape of ``payload`` lies in the training ranges (COM_RANGE for cx and cy,
    GYRATION_RANGE for the radius of gyration); a point mass is in range."""
    lo, hi = COM_RANGE
    g_lo, g_hi = GYRATION_RANGE
    return lo <= payload.cx <= hi and lo <= payload.cy <= hi and g_lo <= payload.gyration <= g_hi


def draw_shapes(rng: np.random.Generator, M) -> np.ndarray:
    """Random shapes in the training ranges for objects of mass ``M`` [kg] (n,): (n, 3) of (cx [m],
    cy [m], I_com [kg m^2]), cx and cy uniform in COM_RANGE, the radius of gyration k uniform in
    GYRATION_RANGE and I_com = M k^2. Draws cx, cy, k for each object in turn from ``rng``."""
    M = np.atleast_1d(np.asarray(M, float))
    u = rng.uniform(size=(len(M), 3))
    lo, hi = COM_RANGE
    g_lo, g_hi = GYRATION_RANGE
    k = g_lo + (g_hi - g_lo) * u[:, 2]
    return np.column_stack([lo + (hi - lo) * u[:, 0], lo + (hi - lo) * u[:, 1], M * k**2])


def rigid_params_of(p) -> np.ndarray:
    """(..., 6) physical (M, B, K, cx, cy, I_com) -> (..., 6) linear (M, M cx, M cy, I, B, K) with
    I = I_com + M (cx^2 + cy^2) [kg m^2] (Payload.rigid_params, batched)."""
    M, B, K, cx, cy, Ic = np.moveaxis(np.asarray(p, float), -1, 0)
    return np.stack([M, M * cx, M * cy, Ic + M * (cx**2 + cy**2), B, K], -1)


def physical_of(theta) -> np.ndarray:
    """(..., 6) linear (M, M cx, M cy, I, B, K) -> (..., 6) physical (M, B, K, cx, cy, I_com): the inverse
    of rigid_params_of, cx = (M cx) / M, cy = (M cy) / M, I_com = I - M (cx^2 + cy^2). For an estimate:
    nothing is validated (M may be 0 or negative, I_com negative)."""
    M, Mcx, Mcy, inertia, B, K = np.moveaxis(np.asarray(theta, float), -1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cx, cy = Mcx / M, Mcy / M
    return np.stack([M, B, K, cx, cy, inertia - M * (cx**2 + cy**2)], -1)


# The paper's objects (M, B, K) and the figure each is listed in.
OBJECTS: dict[str, tuple[float, float, float]] = {
    "alpha": (1.0, 2.0, 8.0),    # Figs 6, 8, 10
    "beta": (5.0, 7.0, 4.0),     # Fig. 6
    "gamma": (8.0, 3.0, 1.0),    # Figs 6, 8, 10
    "alpha*": (1.0, 2.0, 8.0),   # Fig. 8: alpha's physics, another visual cue
    "beta*": (5.0, 7.0, 4.0),    # Fig. 10: beta's physics, alpha's visual cue
    "alpha'": (2.0, 3.0, 7.0),   # Fig. 12: unknown objects (Section 4.4)
    "beta'": (4.0, 6.0, 5.0),    # Fig. 12
    "gamma'": (9.0, 2.0, 2.0),   # Fig. 12
}

# Named object sets: (figure, ((object, cue), ...)). Cues index manip.physics.retina.CUES.
OBJECT_SETS: dict[str, tuple[str, tuple[tuple[str, int], ...]]] = {
    "fig6": ("Fig. 6 (Section 4.1, somatic)", (("alpha", 0), ("beta", 1), ("gamma", 2))),
    "fig8": ("Fig. 8 (Section 4.2, visual)", (("alpha", 0), ("alpha*", 1), ("gamma", 2))),
    "fig10": ("Fig. 10 (Section 4.3, both)", (("alpha", 0), ("beta*", 0), ("gamma", 2))),
    "fig12": ("Fig. 12 (Section 4.4, unknown objects)", (("alpha'", 0), ("beta'", 1), ("gamma'", 2))),
}


# Section 6.3: objects spread over ranges [kg, N s/m, N/m] by the Halton sequence (bases 2, 3, 5),
# so that the sets of 3, 6 and 9 are nested and evenly spread, and held-out objects later in it.
SPREAD_RANGES = ((1.0, 9.0), (1.0, 7.0), (1.0, 8.0))
SPREAD_SETS = {"spread3": range(1, 4), "spread6": range(1, 7), "spread9": range(1, 10), "spread-test": range(20, 24),
               "ranges": range(0)}  # ranges: no objects, so that scheme 2 draws M, B, K from its ranges


def _radical_inverse(i: int, base: int) -> float:
    f, r = 1.0, 0.0
    while i:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def spread_objects(indices) -> tuple[Payload, ...]:
    """Objects h<i> (held-out: u<i>) at the Halton points ``indices`` in SPREAD_RANGES, rounded to 0.01."""
    out = []
    for i in indices:
        p = [round(lo + (hi - lo) * _radical_inverse(i, b), 2) for (lo, hi), b in zip(SPREAD_RANGES, (2, 3, 5))]
        out.append(Payload(f"{'u' if i >= 20 else 'h'}{i}", *p))
    return tuple(out)


# Section 7's object classes: a class is a visual cue and a box of (M, B, K) within +-box of its
# mean in each parameter (default 8 %), so that a look tells the class but not the exact object.
# Every box lies inside the training ranges of the experiment of that model (estimation-arm: M 1-9,
# B 1-8, K 1-9; the cart estimates M alone, 1-9 kg, B = K = 0). (name, mean (M, B, K), cue).
CLASS_SETS: dict[str, tuple[tuple[str, tuple[float, float, float], int], ...]] = {
    "arm": (("sponge", (2.0, 6.0, 3.0), 0), ("bottle", (5.0, 2.0, 7.0), 1), ("brick", (8.0, 4.0, 2.0), 2)),
    "cart": (("small", (2.0, 0.0, 0.0), 0), ("medium", (4.5, 0.0, 0.0), 1), ("large", (8.0, 0.0, 0.0), 2)),
}
TEST_CORNERS = (("a", (1, -1, 1)), ("b", (-1, 1, -1)))  # two corners of each class's box, at +-corner


def class_set(name: str) -> tuple[tuple[str, tuple[float, float, float], int], ...]:
    """The classes of a named class set (CLASS_SETS)."""
    if name not in CLASS_SETS:
        raise InputError(f"unknown class set {name!r}: expected one of {', '.join(CLASS_SETS)}")
    return CLASS_SETS[name]


def class_test_objects(name: str, corner: float = 0.06) -> tuple[Payload, ...]:
    """Two test objects per class of set ``name``, at corners of +-``corner`` around its mean (none
    at a mean), each with its class's cue: <class>-a at (1 + c, 1 - c, 1 + c) times the mean, <class>-b
    at (1 - c, 1 + c, 1 - c)."""
    return tuple(Payload(f"{cls}-{tag}", *(round(v * (1 + corner * s), 6) for v, s in zip(mean, signs)), cue=cue)
                 for cls, mean, cue in class_set(name) for tag, signs in TEST_CORNERS)


def named_object(name: str, cue: int | None = None) -> Payload:
    """The paper's object ``name`` (alpha, beta, gamma, alpha*, beta*, alpha', beta', gamma')."""
    if name not in OBJECTS:
        raise InputError(f"unknown object {name[:MAX_NAME]!r}: expected one of {', '.join(OBJECTS)} or NAME=M,B,K")
    return Payload(name, *OBJECTS[name], cue=cue)


def object_set(name: str) -> tuple[Payload, ...]:
    """The objects of a named set (fig6, fig8, fig10, fig12 with their visual cues; the spread
    sets of Section 6.3 without)."""
    if name in SPREAD_SETS:
        return spread_objects(SPREAD_SETS[name])
    if name not in OBJECT_SETS:
        raise InputError(f"unknown object set {name!r}: expected one of {', '.join([*OBJECT_SETS, *SPREAD_SETS])}")
    return tuple(named_object(obj, cue) for obj, cue in OBJECT_SETS[name][1])


def parse_object(spec: str, cue: int | None = None) -> Payload:
    """Parse ``NAME`` (a paper object), ``NAME=M,B,K`` (a custom point mass) or ``NAME=M,B,K,cx,cy,I_com``
    (a custom object with shape), as given to --object."""
    if not isinstance(spec, str):
        raise InputError(f"object {spec!r}: expected NAME or NAME=M,B,K")
    if "=" not in spec:
        return named_object(spec.strip(), cue)
    name, _, values = spec.partition("=")
    parts = values.split(",")
    if len(parts) not in (3, 6):
        raise InputError(f"object {spec[:80]!r}: expected NAME=M,B,K with three numbers (a point mass) or "
                         f"NAME=M,B,K,cx,cy,I_com with six, got {len(parts)}")
    try:
        v = [float(p) for p in parts]
    except ValueError:
        what = "M, B, K" if len(parts) == 3 else "M, B, K, cx, cy, I_com"
        raise InputError(f"object {spec[:80]!r}: {what} must be numbers") from None
    return Payload.of_row(name.strip(), v, cue)


def parse_objects(specs: list[str]) -> tuple[Payload, ...]:
    """Parse repeated --object options; object i gets visual cue i. Names must be unique."""
    objs = tuple(parse_object(s, cue=i) for i, s in enumerate(specs))
    names = [o.name for o in objs]
    if len(set(names)) != len(names):
        raise InputError(f"objects {names}: names must be unique")
    return objs
