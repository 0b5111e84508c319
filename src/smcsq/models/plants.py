"""Plant models: the N-cart mass-spring-damper chain, the longitudinal jet aircraft,
and plants given as matrices (inline or from ``.npz`` / ``.mat`` files).

:class:`Plant` is the linear plant every layer above works with (``smcsq.Plant``);
the functions are pure and return one.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.errors import InputError
from ..base.spec import Array, frozen_array


@dataclass(frozen=True)
class AirData:
    """Indices of the air-data states a gust acts through (design notes section 4).

    ``airspeed`` is V_t, ``flight_path`` is gamma_fp = theta - alpha and ``pitch`` is
    theta; ``trim_airspeed`` (ft/s) converts the vertical gust into an angle of attack.
    ``gust_inputs`` (n, 2), when given, is the plant's own first-order response to the
    gust, ``xdot += gust_inputs @ [u_g, w_g]`` (ft/s), used for ``injection: plant`` in
    place of the formula of design notes section 4 (the linearisation of a nonlinear
    plant, :mod:`smcsq.simulation.nonlinear`).
    """

    airspeed: int
    flight_path: int
    pitch: int
    trim_airspeed: float
    gust_inputs: Array | None = None
    # The sideslip state of a six-degree-of-freedom plant (None: longitudinal only); then
    # gust_inputs is (n, 3), the responses to [u_g, w_g, v_g] (smcsq.f16.sixdof; only
    # ``injection: plant``).
    sideslip: int | None = None


@dataclass(frozen=True)
class Plant:
    """Linear time-invariant plant ``xdot = A x + B u`` with names and units."""

    name: str
    A: Array
    B: Array
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    C: Array | None = None
    airdata: AirData | None = None
    description: str = ""

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    def state_index(self, name: str) -> int:
        return self.state_names.index(name)

    @classmethod
    def from_ss(cls, sys: object, *, state_names: tuple[str, ...] | list[str] | None = None,
                input_names: tuple[str, ...] | list[str] | None = None,
                state_units: tuple[str, ...] | list[str] | None = None,
                input_units: tuple[str, ...] | list[str] | None = None,
                name: str = "state_space") -> Plant:
        """A plant from a continuous-time ``control.StateSpace`` (or any object with
        ``A``, ``B`` and optionally ``C``, ``D``, ``dt``, ``state_labels``,
        ``input_labels``); see :func:`from_state_space`."""
        return from_state_space(sys, state_names=state_names, input_names=input_names,
                                state_units=state_units, input_units=input_units, name=name)

    def to_data(self) -> dict[str, object]:
        """The plant as a scenario file's ``plant:`` entry (``model: matrix``)."""
        out: dict[str, object] = {"model": "matrix", "A": self.A.tolist(),
                                  "B": self.B.tolist(), "state_names": list(self.state_names),
                                  "input_names": list(self.input_names),
                                  "state_units": list(self.state_units),
                                  "input_units": list(self.input_units)}
        if self.C is not None:
            out["C"] = self.C.tolist()
        if self.airdata is not None:
            air = self.airdata
            out["airdata"] = {"airspeed": self.state_names[air.airspeed],
                              "flight_path": self.state_names[air.flight_path],
                              "pitch": self.state_names[air.pitch]}
            out["trim_airspeed"] = air.trim_airspeed
        return out

# Stevens & Lewis, Aircraft Control and Simulation, Example 3.8-1 (F-16, V_t = 502 ft/s,
# h = 0, xcg = 0.30): published A in states [V_t, alpha, theta, q].
F16_A_PUBLISHED = np.array([
    [-2.0244e-2, 7.8763, -32.170, -0.65020],
    [-2.5372e-4, -1.0190, 0.0, 0.90484],
    [0.0, 0.0, 0.0, 1.0],
    [7.9472e-11, -2.4982, 0.0, -1.3861],
])
F16_TRIM_AIRSPEED = 502.0  # ft/s
# z = P x maps [V_t, alpha, theta, q] to [V_t, gamma_fp, q, theta], gamma_fp = theta - alpha.
F16_TO_FLIGHT_PATH = np.array([
    [1.0, 0.0, 0.0, 0.0],
    [0.0, -1.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0, 0.0],
])
# Thesis eq. 133 (inputs [elevator, throttle]).
THESIS_B = np.array([[0.069, 0.191], [0.130, 0.011], [-9.383, 0.039], [0.0, 0.0]])
# F-16's own B at the same trim, linearised from the Stevens & Lewis tables, in
# [V_t, gamma_fp, q, theta] (elevator per rad, throttle 0..1).
F16_B = np.array([[9.7534, 26.131], [0.12323, 2.0566e-3], [-10.4526, 0.0], [0.0, 0.0]])

AIRCRAFT_STATES = ("V_t", "gamma_fp", "q", "theta")
AIRCRAFT_STATE_UNITS = ("ft/s", "rad", "rad/s", "rad")
AIRCRAFT_INPUTS = ("elevator", "throttle")
AIRCRAFT_INPUT_UNITS = ("rad", "1")


def _per_item(value: float | Sequence[float], count: int, what: str, path: tuple[str, ...]
              ) -> Array:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(count, float(arr[0]))
    if arr.shape != (count,):
        raise InputError.single(
            f"{what} needs one value or a list of {count}, got {arr.size}", path)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InputError.single(f"{what} must be finite and >= 0, got {arr.tolist()}", path)
    return arr


def _actuated_carts(actuated: Sequence[int], carts: int) -> list[int]:
    """The actuated carts' numbers (1-based), checked: some, in ``1..carts``, distinct."""
    actuated = list(actuated)
    if not actuated:
        raise InputError.single("at least one cart must be actuated", ("plant", "actuated_carts"))
    for c in actuated:
        if not 1 <= c <= carts:
            raise InputError.single(
                f"actuated cart {c} is not in 1..{carts}", ("plant", "actuated_carts"))
    if len(set(actuated)) != len(actuated):
        raise InputError.single(f"actuated carts repeat: {actuated}", ("plant", "actuated_carts"))
    return actuated


def _chain_laplacian(w: Array) -> Array:
    """The Laplacian of a chain of ``len(w) + 1`` carts whose links ``i, i + 1`` have the
    weights ``w`` (negative semi-definite: ``-w`` on the diagonal per link)."""
    carts = len(w) + 1
    lap = np.zeros((carts, carts))
    for i, wi in enumerate(w):
        lap[i, i] -= wi
        lap[i + 1, i + 1] -= wi
        lap[i, i + 1] += wi
        lap[i + 1, i] += wi
    return lap


def mass_spring_damper(carts: int = 4, actuated: Sequence[int] = (1, 4),
                       mass: float | Sequence[float] = 1.0,
                       stiffness: float | Sequence[float] = 36.0,
                       damping: float | Sequence[float] = 0.6) -> Plant:
    """N-cart chain with springs and dampers only between neighbouring carts.

    Parameters
    ----------
    carts
        Number of carts N >= 2.
    actuated
        1-based numbers of the carts that carry a force input, in input order.
    mass
        Cart masses (kg): one value or N values.
    stiffness, damping
        Spring constants (N/m) and damper constants (N s/m) of the N-1 links between
        carts i and i+1: one value or N-1 values.

    Returns
    -------
    Plant
        States ``[cart1_pos .. cartN_pos, cart1_vel .. cartN_vel]`` and inputs
        ``u1 ..`` (force on the actuated carts). With no spring to ground A has a
        double eigenvalue at zero: the chain can translate freely.

    Notes
    -----
    Section 4.1 of the thesis, with the typo of eq. 87 (``b(y2 - y1dot)``) corrected:
    eq. 99-102 give ``A = [[0, I], [M^-1 K_L, M^-1 D_L]]`` where ``K_L`` and ``D_L`` are
    the chain Laplacians weighted by the link constants.
    """
    if carts < 2:
        raise InputError.single(f"carts must be >= 2, got {carts}", ("plant", "carts"))
    m = _per_item(mass, carts, "mass", ("plant", "mass"))
    if np.any(m <= 0):
        raise InputError.single(f"every mass must be > 0, got {m.tolist()}", ("plant", "mass"))
    k = _per_item(stiffness, carts - 1, "stiffness", ("plant", "stiffness"))
    b = _per_item(damping, carts - 1, "damping", ("plant", "damping"))
    actuated = _actuated_carts(actuated, carts)
    minv = np.diag(1.0 / m)
    A = np.block([[np.zeros((carts, carts)), np.eye(carts)],
                  [minv @ _chain_laplacian(k), minv @ _chain_laplacian(b)]])
    big = float(np.abs(A).max())
    if not big <= MAX_ENTRY:
        raise InputError.single(
            f"mass, stiffness and damping give A an entry of magnitude {big:.3g}, beyond "
            f"{MAX_ENTRY:g}: the design's matrix functions do not resolve such a plant "
            "(rescale the units)", ("plant", "mass"))
    B = np.zeros((2 * carts, len(actuated)))
    for j, c in enumerate(actuated):
        B[carts + c - 1, j] = 1.0 / m[c - 1]
    names = tuple(f"cart{i}_pos" for i in range(1, carts + 1)) + tuple(
        f"cart{i}_vel" for i in range(1, carts + 1))
    units = ("m",) * carts + ("m/s",) * carts
    return Plant(
        name="mass_spring_damper", A=frozen_array(A), B=frozen_array(B), state_names=names,
        state_units=units, input_names=tuple(f"u{j + 1}" for j in range(len(actuated))),
        input_units=("N",) * len(actuated),
        description=f"{carts}-cart mass-spring-damper, forces on carts {actuated}")


def flight_path_A() -> Array:
    """The substitute aircraft A in states ``[V_t, gamma_fp, q, theta]``: ``P A P^-1``.

    The thesis does not print its A matrix; this is the Stevens & Lewis F-16
    (Example 3.8-1) transformed with ``z = P x`` (design notes section 2).
    """
    P = F16_TO_FLIGHT_PATH
    return P @ F16_A_PUBLISHED @ np.linalg.inv(P)


def longitudinal_aircraft(variant: str = "thesis_longitudinal") -> Plant:
    """Longitudinal jet aircraft: ``thesis_longitudinal`` (substitute A, thesis B) or
    ``f16_longitudinal`` (substitute A, the F-16's own B)."""
    B = {"thesis_longitudinal": THESIS_B, "f16_longitudinal": F16_B}.get(variant)
    if B is None:
        raise InputError.single(
            f"unknown aircraft variant {variant!r}; valid: thesis_longitudinal, f16_longitudinal",
            ("plant", "model"))
    source = "thesis eq. 133" if variant == "thesis_longitudinal" else "F-16 tables"
    return Plant(
        name=variant, A=frozen_array(flight_path_A()), B=frozen_array(B),
        state_names=AIRCRAFT_STATES, state_units=AIRCRAFT_STATE_UNITS,
        input_names=AIRCRAFT_INPUTS, input_units=AIRCRAFT_INPUT_UNITS,
        airdata=AirData(airspeed=0, flight_path=1, pitch=3, trim_airspeed=F16_TRIM_AIRSPEED),
        description=("Stevens & Lewis F-16 A (502 ft/s, sea level) in [V_t, gamma_fp, q, theta]"
                     f" with B from {source}"))


def matrix_plant(A: object, B: object, *, C: object | None = None, name: str = "inline",
                 state_names: Sequence[str] | None = None,
                 state_units: Sequence[str] | None = None,
                 input_names: Sequence[str] | None = None,
                 input_units: Sequence[str] | None = None,
                 airdata: dict[str, str] | None = None, trim_airspeed: float | None = None,
                 path: tuple[str | int, ...] = ("plant",)) -> Plant:
    """A plant from explicit matrices, checked for shape, type, size and magnitude."""
    A, B = _checked_matrices(A, B, path)
    n, m = B.shape
    Cm = None
    if C is not None:
        Cm = real_matrix(C, "C", (*path, "C"))
        if Cm.ndim != 2 or Cm.shape[1] != n or not np.all(np.isfinite(Cm)):
            raise InputError.single(f"C must be a finite matrix with {n} columns, got shape "
                                    f"{Cm.shape}", (*path, "C"))
    snames = tuple(state_names) if state_names is not None else tuple(
        f"x{i + 1}" for i in range(n))
    inames = tuple(input_names) if input_names is not None else tuple(
        f"u{j + 1}" for j in range(m))
    sunits = tuple(state_units) if state_units is not None else ("",) * n
    iunits = tuple(input_units) if input_units is not None else ("",) * m
    _check_names(snames, inames, sunits, iunits, n, m, path)
    air = None
    if airdata is not None:
        try:
            idx = {k: snames.index(v) for k, v in airdata.items()}
        except ValueError as exc:
            raise InputError.single(f"airdata names a state that does not exist ({exc}); "
                                    f"states: {list(snames)}", (*path, "airdata")) from None
        if trim_airspeed is None or trim_airspeed <= 0:
            raise InputError.single("airdata needs trim_airspeed > 0 (ft/s)",
                                    (*path, "trim_airspeed"))
        air = AirData(idx["airspeed"], idx["flight_path"], idx["pitch"], float(trim_airspeed))
    return Plant(name=name, A=frozen_array(A), B=frozen_array(B), state_names=snames,
                 state_units=sunits, input_names=inames, input_units=iunits,
                 C=None if Cm is None else frozen_array(Cm), airdata=air)


def _checked_matrices(A: object, B: object, path: tuple[str | int, ...]
                      ) -> tuple[Array, Array]:
    """``A`` (n x n, n >= 1) and ``B`` (n x m, 1 <= m <= n) of :func:`matrix_plant` as
    float arrays, or an InputError naming the matrix: shape, size, finite, magnitude."""
    A = real_matrix(A, "A", (*path, "A"))
    B = real_matrix(B, "B", (*path, "B"))
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise InputError.single(f"A must be a non-empty square matrix, got shape {A.shape}",
                                (*path, "A"))
    n = A.shape[0]
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise InputError.single(f"B must have {n} rows (one per state) and at least one "
                                f"column, got shape {B.shape}", (*path, "B"))
    m = B.shape[1]
    if n > MAX_STATES:
        raise InputError.single(f"the plant has {n} states; at most {MAX_STATES} are "
                                "supported (the LQR design and the stabilisability checks "
                                "take minutes beyond)", (*path, "A"))
    if m > n:
        raise InputError.single(f"B has {m} columns for {n} states: at most as many inputs "
                                "as states", (*path, "B"))
    for label, M in (("A", A), ("B", B)):
        if not np.all(np.isfinite(M)):
            raise InputError.single(f"{label} has non-finite entries", (*path, label))
        big = float(np.abs(M).max(initial=0.0))
        if big > MAX_ENTRY:
            raise InputError.single(
                f"{label} has an entry of magnitude {big:.3g}, beyond {MAX_ENTRY:g}: the "
                "design's matrix functions do not resolve such a plant (rescale its units)",
                (*path, label))
    return A, B


def _check_names(snames: tuple[str, ...], inames: tuple[str, ...], sunits: tuple[str, ...],
                 iunits: tuple[str, ...], n: int, m: int, path: tuple[str | int, ...]
                 ) -> None:
    """The state and input names and units of :func:`matrix_plant`: one per state (of
    ``n``) and input (of ``m``), names unique, usable as keys of dotted paths, none
    shared or reserved."""
    for label, names, count in (("state_names", snames, n), ("input_names", inames, m),
                                ("state_units", sunits, n), ("input_units", iunits, m)):
        if len(names) != count:
            raise InputError.single(f"{label} needs {count} entries, got {len(names)}",
                                    (*path, label))
    for label, names in (("state_names", snames), ("input_names", inames)):
        if len(set(names)) != len(names):
            raise InputError.single(f"{label} must be unique, got {list(names)}", (*path, label))
        reserved = [v for v in names if v == "total" or re.fullmatch(r"s\d+", v) or not
                    re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", v)]
        if reserved:
            raise InputError.single(
                f"{label} {reserved} are not usable: names start with a letter and hold "
                "letters, digits and _ (they are keys of dotted paths); 'total' and s1, "
                "s2, .. are the metrics' own variables (summed rows, sliding variable)",
                (*path, label))
    if set(snames) & set(inames):
        raise InputError.single(f"a state and an input share the name(s) "
                                f"{sorted(set(snames) & set(inames))}: metrics would mix them",
                                (*path, "input_names"))


# Plants smcsq designs for: states (400 is the 200-cart chain) and entry magnitudes.
MAX_STATES = 400
MAX_ENTRY = 1e12


def real_matrix(value: object, label: str, path: tuple[str | int, ...]) -> Array:
    """``value`` as a float array; refuse text, records and complex entries by name."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError.single(f"{label} is not a matrix of numbers ({exc})", path) from None
    if arr.dtype.kind == "c":
        if np.any(np.imag(arr) != 0):
            raise InputError.single(f"{label} has complex entries; a plant is real", path)
        arr = np.real(arr)
    if arr.dtype.kind not in "biuf":
        raise InputError.single(f"{label} must hold real numbers, got {arr.dtype} data "
                                f"({arr.dtype.kind!r})", path)
    return arr.astype(float)


_DEFAULT_LABEL = re.compile(r"^[xu]\[\d+\]$")  # python-control's default x[0], u[0]


def from_state_space(sys: object, *, state_names: Sequence[str] | None = None,
                     input_names: Sequence[str] | None = None,
                     state_units: Sequence[str] | None = None,
                     input_units: Sequence[str] | None = None,
                     name: str = "state_space") -> Plant:
    """A plant from a continuous-time ``control.StateSpace``.

    Works with any object that has ``A`` and ``B`` (and optionally ``C``, ``D``,
    ``dt``, ``state_labels``, ``input_labels``), so python-control need not be imported
    here. The system's own labels become the names unless they are python-control's
    defaults (``x[0]``, ``u[0]``), which become smcsq's (``x1``, ``u1``).

    Raises
    ------
    InputError
        For a discrete-time system, a nonzero ``D`` (the laws are state feedback on
        ``xdot = A x + B u``), or matrices of the wrong shape.
    """
    for attr in ("A", "B"):
        if not hasattr(sys, attr):
            raise InputError.single(f"a plant needs matrices A and B; {type(sys).__name__} "
                                    f"has no {attr}", ("plant",))
    dt = getattr(sys, "dt", 0)
    if dt not in (0, None) and dt is not False:
        raise InputError.single(f"the system is discrete-time (dt = {dt}); smcsq needs a "
                                "continuous-time plant (control.d2c, or build it with dt=0)",
                                ("plant",))
    D = getattr(sys, "D", None)
    if D is not None and np.size(D) and np.any(np.asarray(D, dtype=float) != 0):
        raise InputError.single("D must be zero: the laws are state feedback on "
                                "xdot = A x + B u, where a feed-through has no place",
                                ("plant",))

    def labels(given: Sequence[str] | None, attr: str) -> list[str] | None:
        if given is not None:
            return list(given)
        own = getattr(sys, attr, None)
        if own is None:
            return None
        own = [str(v) for v in own]
        return None if all(_DEFAULT_LABEL.match(v) for v in own) else own

    C = getattr(sys, "C", None)
    C = None if C is None or np.size(C) == 0 else C
    return matrix_plant(np.asarray(sys.A), np.asarray(sys.B),  # type: ignore[attr-defined]
                        C=C, name=name, state_names=labels(state_names, "state_labels"),
                        input_names=labels(input_names, "input_labels"),
                        state_units=state_units, input_units=input_units)


def _text_list(value: object) -> list[str] | None:
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value))
    return [str(v).strip() for v in arr.ravel()]


# The arrays a plant file may hold (any other is an error: a misspelt ``state_names``
# must not be dropped silently).
PLANT_FILE_ARRAYS = ("A", "B", "C", "D", "state_names", "input_names", "state_units",
                     "input_units")


def load_plant_file(file: Path, path: tuple[str | int, ...] = ("plant",), **names: object
                    ) -> Plant:
    """Read ``A``, ``B`` and optionally ``C``, ``D`` (zero: the laws are state feedback,
    so a feed-through has no place), ``state_names``, ``input_names``, ``state_units``,
    ``input_units`` from a ``.npz`` or MATLAB ``.mat`` file; any other array is an
    error naming the ones read."""
    if not file.is_file():
        raise InputError.single(f"plant file {str(file)!r} does not exist", (*path, "path"))
    suffix = file.suffix.lower()
    if suffix not in (".npz", ".mat"):
        raise InputError.single(f"plant file must be .npz or .mat, got {file.name!r}",
                                (*path, "path"))
    try:
        content = _read_npz(file, path) if suffix == ".npz" else _read_mat(file, path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError.single(f"cannot read plant file {str(file)!r}: {exc}",
                                (*path, "path")) from None
    for key in ("A", "B"):
        if key not in content:
            raise InputError.single(f"plant file {file.name!r} has no array {key!r} "
                                    f"(found: {sorted(content)})", (*path, "path"))
    unknown = sorted(k for k in content if k not in PLANT_FILE_ARRAYS)
    if unknown:
        from difflib import get_close_matches

        hints = [f"{k!r} (did you mean {close[0]!r}?)" if (
            close := get_close_matches(k, PLANT_FILE_ARRAYS, n=1)) else repr(k)
                 for k in unknown]
        raise InputError.single(f"plant file {file.name!r} has array(s) smcsq does not read: "
                                f"{', '.join(hints)}; it reads {', '.join(PLANT_FILE_ARRAYS)}",
                                (*path, "path"))
    if "D" in content:
        D = np.asarray(content["D"], dtype=float)
        if D.size and np.any(D != 0):
            raise InputError.single(f"plant file {file.name!r}: D must be zero (the laws are "
                                    "state feedback on xdot = A x + B u; a feed-through D "
                                    "has no place in them)", (*path, "path"))
    meta = {k: _text_list(content.get(k)) for k in
            ("state_names", "input_names", "state_units", "input_units")}
    meta.update({k: v for k, v in names.items() if v is not None})
    return matrix_plant(content["A"], content["B"], C=content.get("C"), name=file.stem,
                        path=path, **meta)  # type: ignore[arg-type]


_MAX_FILE_VALUES = (MAX_STATES + 1) ** 2


def _check_shapes(shapes: dict[str, tuple[int, ...]], file: Path,
                  path: tuple[str | int, ...]) -> None:
    """Refuse an array too big for any plant smcsq designs for, before it is loaded."""
    for key, shape in shapes.items():
        size = int(np.prod(shape)) if shape else 1
        if size > _MAX_FILE_VALUES:
            raise InputError.single(
                f"array {key!r} in {file.name!r} has shape {shape}: at most {MAX_STATES} "
                "states are supported", (*path, "path"))


def _read_npz(file: Path, path: tuple[str | int, ...]) -> dict[str, object]:
    """The arrays of an ``.npz``, their shapes checked from the headers before loading
    (a few compressed megabytes can hold gigabytes of zeros)."""
    data = np.load(file, allow_pickle=False)
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError.single(f"plant file {file.name!r} is not an .npz archive (it holds "
                                "a single array; write A and B with numpy.savez)",
                                (*path, "path"))
    with data:
        shapes = {}
        for key in data.files:
            with data.zip.open(key + ".npy") as fh:
                version = np.lib.format.read_magic(fh)
                shape, _, _ = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                               else np.lib.format.read_array_header_2_0(fh))
            shapes[key] = shape
        _check_shapes(shapes, file, path)
        return {k: data[k] for k in data.files}


def _read_mat(file: Path, path: tuple[str | int, ...]) -> dict[str, object]:
    from scipy.io import loadmat, whosmat

    info = {name: (shape, kind) for name, shape, kind in whosmat(file)}
    for key, (_, kind) in info.items():
        if key in ("A", "B", "C") and kind not in ("double", "single", "int8", "int16",
                                                   "int32", "int64", "uint8", "uint16",
                                                   "uint32", "uint64", "logical"):
            raise InputError.single(f"array {key!r} in {file.name!r} is a MATLAB {kind}, "
                                    "not a numeric matrix", (*path, "path"))
    _check_shapes({k: v[0] for k, v in info.items()}, file, path)
    return {k: v for k, v in loadmat(file).items() if not k.startswith("__")}
