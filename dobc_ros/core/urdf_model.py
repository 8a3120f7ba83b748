"""Nominal manipulator models from a URDF (``plant: urdf``), computed by Pinocchio.

A serial arm with the listed ``joints`` (revolute or prismatic, one chain) is the
eq. (3) plant with ``n = 2``, ``m = len(joints)``, state ``x = [q; q']`` in
``joints`` order and input ``u = tau`` (joint torques / forces):

    q'' = M(q)^-1 (tau - h(q, q')),   F(x) = -M(q)^-1 h(q, q'),   G(x) = M(q)^-1

with ``M`` the joint-space inertia matrix (``pinocchio.crba``) and
``h = C(q, q') q' + g(q)`` the Coriolis, centrifugal and gravity torques
(``pinocchio.nonLinearEffects``). The joints of the URDF that are not listed are
locked at their neutral configuration (0 for revolute and prismatic joints) with
``pinocchio.buildReducedModel``; fixed joints are merged by the parser.

This is the *model* the observer and the controller know: ``dF = dG = d = 0``.
What the real robot adds (payload, friction, damping, disturbances) is the
compound disturbance the observer (eq. 44-47) and the fuzzy term estimate.

Pinocchio (PyPI ``pin``, the ``robots`` extra) is imported when a model is built,
never at import time, so :mod:`dobc_ros.core` stays importable without it.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError
from .plants import Plant

Array = NDArray[np.float64]

#: Pinocchio joint short names (``JointModel.shortname()``) accepted for a listed joint
ALLOWED_JOINTS = {"JointModelRX": "revolute", "JointModelRY": "revolute", "JointModelRZ": "revolute",
                  "JointModelRevoluteUnaligned": "revolute", "JointModelPX": "prismatic", "JointModelPY": "prismatic",
                  "JointModelPZ": "prismatic", "JointModelPrismaticUnaligned": "prismatic"}


def import_pinocchio() -> Any:
    """``pinocchio``, or a ConfigError that says how to install it."""
    try:
        return importlib.import_module("pinocchio")
    except ImportError:
        raise ConfigError("plant 'urdf' needs Pinocchio: pip install pin (or the 'robots' extra: pip install 'dobc_ros[robots]')") from None


def read_urdf(urdf_file: str, robot_description: str) -> str:
    """The URDF XML from exactly one of a path and an XML string.

    Raises
    ------
    ConfigError
        Neither or both given, or the file cannot be read.
    """
    if bool(urdf_file) == bool(robot_description):
        raise ConfigError("plant 'urdf' needs exactly one of urdf_file (a path) and robot_description (the URDF XML)")
    if robot_description:
        return robot_description
    try:
        return Path(urdf_file).read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read urdf_file {urdf_file}: {exc.strerror}") from None


def _one_line(what: BaseException | str) -> str:
    text = " ".join(str(what).split())
    return text[:200] or type(what).__name__


@contextlib.contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C++ code writes on file descriptor 2 (urdfdom prints its parse errors there).

    Yields a list that holds the captured text once the block ends, so the error can say it in one line.
    """
    said: list[str] = []
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (e.g. captured by a test runner)
        yield said
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield said
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            said.append(tmp.read().decode(errors="replace"))


class UrdfArm:
    """Joint-space dynamics ``M(q)``, ``h(q, q')`` of the listed joints of a URDF.

    Parameters
    ----------
    xml : str
        URDF XML.
    joints : sequence of str
        Controlled joints, in the order of ``q``; each revolute or prismatic, all on one chain.
        Empty: every movable joint of the URDF, in the parser's (depth-first) order.
    gravity : sequence of float, shape (3,)
        Gravity in the URDF's root frame [m/s^2].

    Raises
    ------
    ConfigError
        The URDF does not parse, a joint is unknown, listed twice, of another type,
        or the listed joints are not on one serial chain.
    """

    def __init__(self, xml: str, joints: Sequence[str], gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> None:
        pin = import_pinocchio()
        with _stderr_captured() as said:
            try:
                full = pin.buildModelFromXML(xml)
            except Exception as exc:  # noqa: BLE001 - the parser raises RuntimeError/ValueError with a multi-line text
                failure: BaseException | None = exc
            else:
                failure = None
        if failure is not None:
            detail = f" ({_one_line(said[0])})" if said and said[0].strip() else ""
            raise ConfigError(f"the URDF does not parse: {_one_line(failure)}{detail}")
        names = list(full.names)
        joints = list(joints) or names[1:]
        if not joints:
            raise ConfigError(f"the URDF {full.name!r} has no movable joint")
        if len(set(joints)) != len(joints):
            raise ConfigError(f"joints lists a joint twice: {joints}")
        for j in joints:
            if j not in names[1:]:
                known = ", ".join(n for n in names[1:]) or "none"
                raise ConfigError(f"joint {j!r} is not a movable joint of the URDF {full.name!r} (movable joints: {known})")
            kind = full.joints[full.getJointId(j)].shortname()
            if kind not in ALLOWED_JOINTS:
                raise ConfigError(f"joint {j!r} is a {kind} joint; plant 'urdf' accepts revolute and prismatic joints only")
        ids = [full.getJointId(j) for j in joints]
        for a in ids:
            for b in ids:
                if a < b and a not in full.supports[b] and b not in full.supports[a]:
                    raise ConfigError(f"joints {names[a]!r} and {names[b]!r} are not on one chain "
                                      "(non-serial: plant 'urdf' takes the joints of one serial arm)")
        lock = [i for i in range(1, full.njoints) if i not in ids]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,):
            raise ConfigError(f"gravity must have 3 entries [m/s^2], got {len(g)}")
        model.gravity.linear = g
        self.pin = pin
        self.model = model
        self.data = model.createData()
        self.joints = joints
        self.locked = [names[i] for i in lock]
        # position of joint j of ``joints`` in the reduced model's q and v (nq = nv = 1 for each)
        self._idx = np.array([model.joints[model.getJointId(j)].idx_v for j in joints])
        if model.nq != len(joints) or model.nv != len(joints):
            raise ConfigError(f"the reduced URDF model has nq={model.nq}, nv={model.nv}, expected {len(joints)}")
        self._q = np.zeros(model.nq)
        self._v = np.zeros(model.nv)
        self._in_order = bool(np.array_equal(self._idx, np.arange(len(joints))))
        self._perm = np.ix_(self._idx, self._idx)
        self._lower = np.tril_indices(len(joints), -1)

    def terms(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """``(M(q), h(q, q'))`` in ``joints`` order: shapes (m, m) [kg m^2 / kg] and (m,) [N m / N]."""
        pin = self.pin
        if self._in_order:  # joints listed root to tip: no permutation (the common case; fancy indexing costs us)
            qm, vm = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        else:
            qm, vm = self._q, self._v
            qm[self._idx] = q
            vm[self._idx] = qd
        M = np.array(pin.crba(self.model, self.data, qm))
        M[self._lower] = M.T[self._lower]  # crba fills the upper triangle
        h = np.array(pin.nonLinearEffects(self.model, self.data, qm, vm))
        if self._in_order:
            return M, h
        return M[self._perm], h[self._idx]


class UrdfPlant(Plant):
    """``plant: urdf``: the nominal model ``F = -M^-1 h``, ``G = M^-1`` of a URDF arm (module docstring).

    Parameters
    ----------
    urdf_file, robot_description : str
        A URDF path or the URDF XML (exactly one).
    joints : sequence of str
        Controlled joints in order; ``m = len(joints)``.
    gravity : sequence of float, shape (3,)
        [m/s^2] in the URDF's root frame.
    **kwargs
        :class:`~dobc_ros.core.plants.Plant` parameters (they multiply zero terms here).
    """

    name = "urdf"
    n = 2

    def __init__(self, urdf_file: str = "", robot_description: str = "", joints: Sequence[str] = (),
                 gravity: Sequence[float] = (0.0, 0.0, -9.81), **kwargs: Any) -> None:
        super().__init__(**kwargs)
        import_pinocchio()  # first: without Pinocchio nothing else can be checked
        self.arm = UrdfArm(read_urdf(urdf_file, robot_description), joints, gravity)
        self.m = len(self.arm.joints)
        self._key: bytes = b""
        self._last: tuple[Array, Array] = (np.zeros(0), np.zeros(0))

    def _FG(self, x: Array) -> tuple[Array, Array]:
        """``(F(x), G(x))`` with a one-entry cache (the controller and observer ask for both at one x)."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if key != self._key:
            m = self.m
            M, h = self.arm.terms(x[:m], x[m:])
            try:
                Minv = np.asarray(np.linalg.inv(M), dtype=float)
            except np.linalg.LinAlgError:
                Minv = np.full((m, m), np.nan)  # singular M: check_plant / the divergence check report it
            self._last = (-Minv @ h, Minv)
            self._key = key
        return self._last

    def F(self, x: Array) -> Array:
        """``-M(q)^-1 h(q, q')``, shape (m,)."""
        return self._FG(x)[0].copy()

    def G(self, x: Array) -> Array:
        """``M(q)^-1``, shape (m, m), symmetric positive definite."""
        return self._FG(x)[1].copy()
