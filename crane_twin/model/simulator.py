"""The crane simulator: static-equilibrium start, RK4 blocks, per-step outputs.

``Simulator.advance`` is what both ``crane-twin simulate`` (via
:func:`simulate`) and the ROS simulator node call; it integrates a block of
10 kHz RK4 steps inside the compiled kernel. The step can be chosen
(``step_ns``, :func:`check_step`), so that a run can be repeated at half the
step with the same output rates (the convergence check,
:mod:`crane_twin.design.convergence`); the ROS node always uses ``DT_NS``.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crane_twin import kernels as K
from crane_twin.cases import parse_case
from crane_twin.constants import STEP_NS
from crane_twin.cycle import DRIVE_NAMES, RUN_DURATION_S, operating_cycle
from crane_twin.errors import ConfigError, SimulationDiverged
from crane_twin.model.arrays import DRIVEN_JOINTS, LOCATIONS, build_arrays
from crane_twin.model.decimation import Decimator
from crane_twin.model.loads import LOADS_DECIMATION

__all__ = [
    "COORDINATE_NAMES", "LOCATIONS", "DT_NS", "StepBlock", "Simulator", "SimulationResult", "simulate",
    "static_equilibrium", "specific_force", "check_step",
]

#: The 19 generalised coordinates in the paper's order (eq. 1).
COORDINATE_NAMES = (
    "x_b", "y_b", "z_b", "psi_b", "theta_b", "phi_b",
    "psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c5", "psi_c6", "psi_c7",
    "x_s", "y_s", "z_s", "psi_s", "theta_s", "phi_s",
)
DT_NS = STEP_NS
DT = DT_NS * 1e-9
_STATE = K.STATE_SIZE  # q 19, qd 19, z 7, cached qdd 19, loop guess 19, normal loads 7


def check_step(step_ns, *periods_ns):
    """Check an RK4 step [ns] and return it as an int.

    The step must be a positive even number of nanoseconds (the setpoints are
    sampled at half steps, on the integer ns grid) that divides every output
    period in ``periods_ns`` (so the decimated streams keep their rates and
    sample instants).

    Raises
    ------
    ConfigError
        Naming the step and the allowed values.
    """
    periods = [int(p) for p in periods_ns]
    ok = isinstance(step_ns, (int, np.integer)) and not isinstance(step_ns, bool) and step_ns > 0
    ok = ok and step_ns % 2 == 0 and all(p % step_ns == 0 for p in periods)
    if not ok:
        examples = [s for s in (200_000, 100_000, 50_000, 25_000, 20_000, 12_500, 10_000)
                    if all(p % s == 0 for p in periods) and s % 2 == 0]
        raise ConfigError(
            "step_ns must be a positive even integer number of ns"
            + (f" dividing the output period(s) {', '.join(f'{p} ns' for p in periods)}" if periods else "")
            + f", got {step_ns!r}; allowed e.g. "
            f"{', '.join(map(str, examples))} (default {DT_NS} = 1e-4 s)")
    return int(step_ns)


@dataclass
class StepBlock:
    """Outputs of a block of completed steps, one row per step, at ``time_ns``.

    Attributes
    ----------
    time_ns : int64 (n,)
        Simulation time at the end of each step [ns].
    q, qd : (n, 19)
        Generalised coordinates [m | rad] and velocities.
    drive_effort : (n, 5)
        Drive torques [N·m] / force [N] (telescope) of :data:`DRIVE_NAMES`.
    friction : (n, 7)
        Friction torque [N·m] / force [N] of the 7 crane joints (acts against
        the joint: M q̈ = ... - friction).
    friction_coefficient : (n, 7)
        LuGre μ [-].
    reaction_force, reaction_moment : (n, 7, 3)
        Wrench on link (c,i) from link (c,i-1) at frame (c,i)'s origin, in
        frame (c,i) axes [N], [N·m].
    acceleration : {location: (n, 3)}
        Dynamic acceleration (gravity not included) in the location's
        ISO 2631-1 axes x fore-aft, y lateral, z vertical [m/s²].
    angular_velocity : {location: (n, 3)}
        Angular velocity of the carrying body in its own axes [rad/s].
    orientation : {location: (n, 4)}
        Orientation quaternion (x, y, z, w) of the carrying body (body to world).
    """

    time_ns: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    drive_effort: np.ndarray
    friction: np.ndarray
    friction_coefficient: np.ndarray
    reaction_force: np.ndarray
    reaction_moment: np.ndarray
    acceleration: dict
    angular_velocity: dict
    orientation: dict

    def __len__(self):
        return int(self.time_ns.shape[0])


def _euler_from_rotation(R):
    """(psi, theta, phi) of R = Rz(psi) Ry(theta) Rx(phi)."""
    return math.atan2(R[1, 0], R[0, 0]), -math.asin(max(-1.0, min(1.0, R[2, 0]))), math.atan2(R[2, 1], R[2, 2])


def _initial_guess(arrays, hold):
    """Nominal pose: level base, crane at the drive setpoints, hanging links plumb, seat unloaded."""
    q = np.zeros(19)
    q[2] = arrays.base_height
    for k, joint in enumerate(DRIVEN_JOINTS):
        q[6 + joint] = hold[k]
    Rf, pf = np.empty((9, 3, 3)), np.empty((9, 3))
    K.frames(q, arrays.lengths, Rf, pf)
    # x(c,5) = cos(psi5) x(c,4) - sin(psi5) z(c,4); make it point down.
    down = np.array([0.0, 0.0, -1.0])
    q[10] = math.atan2(-(down @ Rf[4][:, 2]), down @ Rf[4][:, 0])
    q[11] = -0.5 * math.pi  # y(c,6) along x(c,5)
    K.frames(q, arrays.lengths, Rf, pf)
    offset = (arrays.ssup[:, 3:6] - arrays.ssup[:, 0:3]).mean(axis=0)
    q[13:16] = pf[1] + Rf[1] @ offset
    q[16:19] = _euler_from_rotation(Rf[1])
    # Gravity sag of the base and the seat on their vertical springs, so that
    # Newton starts from a supported (not free-falling) state.
    g = arrays.misc[0]
    total = arrays.bodies[:8, 0].sum() + arrays.bodies[8, 0]
    q[2] -= total * g / arrays.bsup[:, 8].sum()
    q[15] -= arrays.bodies[8, 0] * g / arrays.ssup[:, 8].sum()
    return q


def _accelerations(model, q, qdr7, data):
    qdd = np.empty(19)
    ok = K.dynamics(model, data, q, np.zeros(19), np.zeros(7), 0.0, qdr7, np.zeros(7), np.zeros(19), qdd)
    if not ok:
        raise SimulationDiverged("mass matrix not positive definite while searching the static equilibrium")
    return qdd


def static_equilibrium(arrays, hold, tol=1e-11, max_iter=60):
    """Coordinates q at which the crane is at rest with the drives held at ``hold``.

    Newton's method on the generalised accelerations q̈(q) at q̇ = 0, z = 0
    (friction is then exactly zero, so z = 0 is consistent with the rest
    state), with a central-difference Jacobian.

    Returns
    -------
    q : (19,) and the max |q̈| reached [m/s² | rad/s²].
    """
    model, data = arrays.model(), K.Data()
    qdr7 = np.zeros(7)
    qdr7[list(DRIVEN_JOINTS)] = hold
    q = _initial_guess(arrays, hold)
    r = _accelerations(model, q, qdr7, data)
    for _ in range(max_iter):
        J = np.empty((19, 19))
        for k in range(19):
            dq = 1e-6
            qp, qm = q.copy(), q.copy()
            qp[k] += dq
            qm[k] -= dq
            J[:, k] = (_accelerations(model, qp, qdr7, data) - _accelerations(model, qm, qdr7, data)) / (2 * dq)
        step = np.linalg.solve(J, -r)
        # Limit the step so Newton cannot jump to the inverted hanging branch.
        step *= min(1.0, 0.05 / np.abs(step).max())
        q = q + step
        r = _accelerations(model, q, qdr7, data)
        if np.abs(r).max() < tol and np.abs(step).max() < 1e-12:
            break
    return q, float(np.abs(r).max())


@functools.lru_cache(maxsize=1)
def _code_fingerprint():
    """What the equilibrium's bits depend on besides its inputs: the compiled core's sources and
    flags (:data:`kernels.BUILD_ID`), numpy's version (the Newton step's solve) and this module's source."""
    return (K.BUILD_ID, np.__version__, Path(__file__).read_bytes())


def cached_static_equilibrium(arrays, hold):
    """:func:`static_equilibrium`, kept in the per-user cache by a content hash of
    every model array, the hold positions and the code (bit for bit the same q;
    a fresh process also skips the Newton solve's ~1500 evaluations).

    Returns
    -------
    q : (19,) and the max |q̈| reached, as :func:`static_equilibrium`.
    """
    from crane_twin.model import diskcache

    key = diskcache.content_key("equilibrium", *_code_fingerprint(), arrays.base_height, np.asarray(hold, float),
                                *(getattr(arrays, name) for name in ("bodies", "lengths", "bsup", "ssup", "drv",
                                                                     "fric", "pts", "misc")))
    cached = diskcache.load(key)
    if cached is not None and cached.shape == (20,):
        return cached[:19].copy(), float(cached[19])
    q, residual = static_equilibrium(arrays, hold)
    diskcache.store(key, np.append(q, residual))
    return q, residual


class Simulator:
    """19-DOF crane of one load case, started at static equilibrium.

    Parameters
    ----------
    params : CraneParameters
        From :func:`crane_twin.model.parameters.load_parameters`.
    case : str or LoadCase
        Load case (seat damping, friction set, offset, loaded/empty).
    friction, damping : bool
        Switch LuGre friction / all dampers (supports, seat, drives) off,
        e.g. for energy checks. The cases' own D0 still removes seat damping.
    step_ns : int
        RK4 step [ns], :data:`DT_NS` (1e-4 s) by default; see :func:`check_step`.
        :meth:`advance` then takes setpoints at ``time_ns + k*step_ns/2``.
    """

    DT_NS = DT_NS
    coordinate_names = COORDINATE_NAMES
    drive_names = DRIVE_NAMES
    locations = LOCATIONS

    def __init__(self, params, case, *, friction=True, damping=True, step_ns=DT_NS):
        self.step_ns = check_step(step_ns)
        self.case = parse_case(case)
        self.params = params
        self.arrays = build_arrays(params, self.case).variant(friction=friction, damping=damping)
        self.trajectory = operating_cycle(self.case, params)
        self._hold = self.trajectory.positions[0].copy()
        self._model = self.arrays.model()
        self._model_without_supports = self.arrays.model(supports=False)
        self._data = K.Data()
        self.time_ns = 0
        self.stats = np.zeros(4)  # max loop iterations, max loop relative change, evaluations, total loop iterations
        q0, residual = cached_static_equilibrium(self.arrays, self._hold)
        self.equilibrium_residual = residual
        self._state = np.zeros(_STATE)
        self._state[0:19] = q0
        self._cache_input = None
        self._last_qdd = np.zeros(19)

    # ------------------------------------------------------------ state
    def hold_positions(self):
        """Drive setpoints at t = 0 (the cycle's first knot) [rad | m], order :data:`DRIVE_NAMES`."""
        return self._hold.copy()

    @property
    def q(self):
        return self._state[0:19].copy()

    @property
    def qd(self):
        return self._state[19:38].copy()

    @property
    def z(self):
        """LuGre bristle states of the 7 joints."""
        return self._state[38:45].copy()

    def set_state(self, q=None, qd=None, z=None):
        """Overwrite the state (e.g. a disturbed start); invalidates the cached first stage."""
        if q is not None:
            self._state[0:19] = np.asarray(q, float).reshape(19)
        if qd is not None:
            self._state[19:38] = np.asarray(qd, float).reshape(19)
        if z is not None:
            self._state[38:45] = np.asarray(z, float).reshape(7)
        self._cache_input = None

    def _qdr7(self, drive_pos):
        out = np.zeros(7)
        out[list(DRIVEN_JOINTS)] = drive_pos
        return out

    def mass_matrix(self, q=None):
        """Mass matrix M(q) (19 x 19) [kg | kg·m | kg·m²]; default the current q."""
        q = self.q if q is None else np.ascontiguousarray(q, float)
        K.kinematics_and_bias(self._model, self._data, q, np.zeros(19))
        M = np.zeros((19, 19))
        M[:13, :13] = self._data.M_chain
        M[13:, 13:] = self._data.M_seat
        return M

    def bias(self, q=None, qd=None, springs=True):
        """e(q, q̇) of the paper's M q̈ = e + s + d - f: minus the Coriolis, centrifugal and
        gravity terms [N | N·m]; with ``springs`` the support spring-damper forces s are included."""
        q = self.q if q is None else np.ascontiguousarray(q, float)
        qd = self.qd if qd is None else np.ascontiguousarray(qd, float)
        K.kinematics_and_bias(self._model if springs else self._model_without_supports, self._data, q, qd)
        return -self._data.bias

    def energy(self, q=None, qd=None, drive_pos=None):
        """Total mechanical energy [J]: kinetic + gravity + support and drive spring potentials.

        Drive springs are measured from ``drive_pos`` (default the hold positions).
        """
        q = self.q if q is None else np.ascontiguousarray(q, float)
        qd = self.qd if qd is None else np.ascontiguousarray(qd, float)
        drive_pos = self._hold if drive_pos is None else drive_pos
        return float(K.energy(self._model, self._data, q, qd, self._qdr7(drive_pos)))

    def support_forces(self, q=None, qd=None):
        """Forces of the supports at the state (default current) [N], world axes.

        Returns
        -------
        base : (8, 3)
            Force of each base support on the base (Table 1 order).
        seat : (4, 3)
            Force of each seat support on the seat (Table 2 order); the column
            receives the opposite force at the same point.
        """
        q = self.q if q is None else q
        qd = self.qd if qd is None else qd
        base, seat = self.support_force_history(np.reshape(q, (1, 19)), np.reshape(qd, (1, 19)))
        return base[0], seat[0]

    def support_force_history(self, q, qd):
        """Base and seat support forces along a recorded state [N], world axes.

        The compiled kinematics give each sample's frames and body velocities;
        the spring-damper forces of all samples follow in a few array operations
        (a per-sample numpy model took 1.7 ms a sample, doubling ``simulate``).
        :func:`crane_twin.model.loads.support_force_history` is the paper-form
        numpy check of the same numbers (``test/test_model_loads.py``).

        Parameters
        ----------
        q, qd : (n, 19)
            Coordinates [m | rad] and rates.

        Returns
        -------
        base : (n, 8, 3)
        seat : (n, 4, 3)
        """
        q = np.ascontiguousarray(np.reshape(q, (-1, 19)), float)
        qd = np.ascontiguousarray(np.reshape(qd, (-1, 19)), float)
        n = q.shape[0]
        R = np.empty((n, 3, 3, 3))      # bodies 0 (base), 1 (column), 8 (seat)
        p = np.empty((n, 3, 3))
        Vb, Vcol, Vseat = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
        for k in range(n):
            K.kinematics_and_bias(self._model_without_supports, self._data, q[k], qd[k])
            Rf, pf, Vc, Vs = self._data.R, self._data.p, self._data.Vc, self._data.Vs
            R[k], p[k] = Rf[[0, 1, 8]], pf[[0, 1, 8]]
            Vb[k], Vcol[k], Vseat[k] = Vc[5], Vc[6], Vs[5]
        a = self.arrays
        bsup, ssup = np.asarray(a.bsup), np.asarray(a.ssup)
        # base: point P = p0 + R0 r, velocity v = v0 + w0 x P; force -(k (P - P0) + c v)
        P = p[:, None, 0] + np.einsum("nij,sj->nsi", R[:, 0], bsup[:, 0:3])
        v = Vb[:, None, 3:6] + np.cross(Vb[:, None, 0:3], P)
        base = -(bsup[None, :, 6:9] * (P - bsup[None, :, 3:6]) + bsup[None, :, 9:12] * v)
        # seat: relative deflection and velocity in the column's axes
        Rc = R[:, 1]
        P = p[:, None, 2] + np.einsum("nij,sj->nsi", R[:, 2], ssup[:, 0:3])
        Pc = p[:, None, 1] + np.einsum("nij,sj->nsi", Rc, ssup[:, 3:6])
        vrel = (Vseat[:, None, 3:6] + np.cross(Vseat[:, None, 0:3], P)) - (Vcol[:, None, 3:6]
                                                                            + np.cross(Vcol[:, None, 0:3], P))
        local = (ssup[None, :, 6:9] * np.einsum("nji,nsj->nsi", Rc, P - Pc)
                 + ssup[None, :, 9:12] * np.einsum("nji,nsj->nsi", Rc, vrel))
        seat = -np.einsum("nij,nsj->nsi", Rc, local)
        return base, seat

    def accelerations(self, drive_pos=None, drive_vel=None):
        """Generalised accelerations q̈ (19) at the current state and drive input."""
        drive_pos = self._hold if drive_pos is None else np.ascontiguousarray(drive_pos, float)
        drive_vel = np.zeros(5) if drive_vel is None else np.ascontiguousarray(drive_vel, float)
        self._ensure_cache(drive_pos, drive_vel)
        return self._state[45:64].copy()

    def _ensure_cache(self, pos0, vel0):
        key = (pos0.tobytes(), vel0.tobytes())
        if self._cache_input != key:
            if not K.evaluate_state(self._model, self._data, self._state, pos0, vel0):
                raise SimulationDiverged(f"mass matrix lost positive definiteness at t = {self.time_ns * 1e-9:.4f} s")
            self._cache_input = key

    # ------------------------------------------------------------ stepping
    def advance(self, drive_pos, drive_vel) -> StepBlock:
        """Integrate n RK4 steps of ``step_ns``.

        Parameters
        ----------
        drive_pos, drive_vel : arrays (2n+1, 5)
            Drive setpoints [rad | m] and rates at ``time_ns + k*step_ns/2``, k = 0..2n.

        Raises
        ------
        SimulationDiverged
            On a non-finite or runaway state.
        """
        start_ns = self.time_ns
        out = self._advance_arrays(drive_pos, drive_vel)
        times = start_ns + self.step_ns * np.arange(1, out["o_q"].shape[0] + 1, dtype=np.int64)
        return StepBlock(
            time_ns=times, q=out["o_q"], qd=out["o_qd"], drive_effort=out["o_drv"], friction=out["o_f"],
            friction_coefficient=out["o_mu"], reaction_force=out["o_rf"], reaction_moment=out["o_rm"],
            acceleration={loc: out["o_acc"][:, k] for k, loc in enumerate(LOCATIONS)},
            angular_velocity={loc: out["o_angvel"][:, k] for k, loc in enumerate(LOCATIONS)},
            orientation={loc: out["o_quat"][:, k] for k, loc in enumerate(LOCATIONS)},
        )

    def _advance_arrays(self, drive_pos, drive_vel, out=None):
        """:meth:`advance`'s integration, returning the kernel's output arrays as they are.

        For callers that repack the outputs anyway (the node's pipeline): no
        per-location dicts of a :class:`StepBlock`, no step times, and the
        output arrays of an earlier block can be written over.

        Parameters
        ----------
        drive_pos, drive_vel : arrays (2n+1, 5)
            As for :meth:`advance`.
        out : dict, optional
            A dict this method returned for a block of the same n, to be
            overwritten (its contents must no longer be needed); default new arrays.

        Returns
        -------
        out : dict
            ``o_q``, ``o_qd`` (n, 19), ``o_drv`` (n, 5), ``o_f``, ``o_mu`` (n, 7),
            ``o_rf``, ``o_rm`` (n, 7, 3), ``o_acc``, ``o_angvel`` (n, 4, 3) and
            ``o_quat`` (n, 4, 4), locations in :data:`LOCATIONS` order: the
            arrays behind the :class:`StepBlock` fields (``o_drv`` is
            ``drive_effort``, ``o_acc[:, k]`` is ``acceleration[LOCATIONS[k]]``, ...).
        """
        dpos, dvel, n = self._drive_input(drive_pos, drive_vel)
        if out is not None and out["o_q"].shape[0] != n:
            raise ValueError(f"out holds blocks of {out['o_q'].shape[0]} steps, not {n}")
        if out is None:
            out = dict(
                o_q=np.empty((n, 19)), o_qd=np.empty((n, 19)), o_drv=np.empty((n, 5)), o_f=np.empty((n, 7)),
                o_mu=np.empty((n, 7)), o_rf=np.empty((n, 7, 3)), o_rm=np.empty((n, 7, 3)), o_acc=np.empty((n, 4, 3)),
                o_angvel=np.empty((n, 4, 3)), o_quat=np.empty((n, 4, 4)),
            )
        status = K.advance_block(self._model, self._data, self._state, dpos, dvel, self.step_ns * 1e-9,
                                 *out.values(), self.stats)
        self._block_done(status, n, dpos, dvel)
        return out

    def _advance_streams(self, drive_pos, drive_vel, streams):
        """:meth:`advance`'s integration with its outputs decimated in the compiled core.

        Parameters
        ----------
        drive_pos, drive_vel : arrays (2n+1, 5)
            As for :meth:`advance`.
        streams : crane_twin.kernels.StreamBlocks
            The streams' decimators, their state carried from block to block.

        Returns
        -------
        accel, quat, joint, effort, loads : arrays
            What :meth:`crane_twin.kernels.StreamBlocks.advance` returns after its status.
        """
        dpos, dvel, n = self._drive_input(drive_pos, drive_vel)
        status, *streams_out = streams.advance(self._model, self._data, self._state, dpos, dvel, self.step_ns * 1e-9,
                                               self.stats)
        self._block_done(status, n, dpos, dvel)
        return streams_out

    def _drive_input(self, drive_pos, drive_vel):
        """The drive setpoints as the kernel takes them, the block's steps, and the cached first evaluation."""
        dpos = np.ascontiguousarray(drive_pos, dtype=float)
        dvel = np.ascontiguousarray(drive_vel, dtype=float)
        if dpos.ndim != 2 or dpos.shape[1] != 5 or dpos.shape[0] % 2 != 1 or dvel.shape != dpos.shape:
            raise ValueError(f"drive_pos and drive_vel must both have shape (2n+1, 5), got {dpos.shape} and {dvel.shape}")
        self._ensure_cache(dpos[0], dvel[0])
        return dpos, dvel, (dpos.shape[0] - 1) // 2

    def _block_done(self, status, n, dpos, dvel):
        """After the kernel's block of ``n`` steps: the error it reported, or the new time and cache key."""
        end_ns = self.time_ns + self.step_ns * n
        if status != 0:
            self._cache_input = None
            why = "non-finite or runaway state" if status == 1 else "mass matrix not positive definite"
            raise SimulationDiverged(f"{why} within the block ending at t = {end_ns * 1e-9:.4f} s (case {self.case.name})")
        self.time_ns = end_ns
        self._cache_input = (dpos[-1].tobytes(), dvel[-1].tobytes())


def specific_force(acceleration, orientation, gravity=9.81):
    """What an accelerometer fixed to the carrying body reads [m/s²]: the dynamic
    acceleration minus gravity, in the same body (ISO) axes.

    REP 145 (sensor_msgs/Imu) wants this: a resting sensor reads +g upwards.

    Parameters
    ----------
    acceleration : (n, 3)
        Dynamic acceleration in the body's axes (``StepBlock.acceleration[loc]``).
    orientation : (n, 4)
        Body orientation quaternions (x, y, z, w) (``StepBlock.orientation[loc]``).
    gravity : float
        [m/s²]
    """
    acc = np.asarray(acceleration, float)
    x, y, z, w = np.moveaxis(np.asarray(orientation, float), -1, 0)
    # third row of R(q): world z expressed in body axes is R^T e_z = (R[2,0], R[2,1], R[2,2])
    up = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return acc + gravity * up


# ---------------------------------------------------------------- in-process run
@dataclass
class SimulationResult:
    """Decimated time histories of one run.

    Acceleration-rate streams (``accel_time_ns``): ``acceleration``,
    ``angular_velocity`` (anti-aliased), ``orientation`` (sampled). Joint-rate
    streams (``joint_time_ns``): ``q``, ``qd``, ``drive_effort``, ``friction``,
    ``friction_coefficient`` (anti-aliased), and ``base_support_force``
    (n, 8, 3), ``seat_support_force`` (n, 4, 3) [N, world axes] computed from
    those q, q̇ (:meth:`Simulator.support_force_history`).
    Loads-rate streams (``loads_time_ns``): ``reaction_force`` [N],
    ``reaction_moment`` [N·m] (n, 7, 3), the wrench each crane link receives at
    its joint, in its own frame (anti-aliased; :mod:`crane_twin.model.loads`).
    """

    case: str
    duration_s: float
    accel_rate_hz: float
    joint_rate_hz: float
    accel_time_ns: np.ndarray
    acceleration: dict
    angular_velocity: dict
    orientation: dict
    joint_time_ns: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    drive_effort: np.ndarray
    friction: np.ndarray
    friction_coefficient: np.ndarray
    loads_rate_hz: float
    loads_time_ns: np.ndarray
    reaction_force: np.ndarray
    reaction_moment: np.ndarray
    base_support_force: np.ndarray
    seat_support_force: np.ndarray
    stats: dict = field(default_factory=dict)

    def arrays(self) -> dict:
        """Flat name -> array mapping (the ``.npz`` content)."""
        out = {"accel_time_ns": self.accel_time_ns, "joint_time_ns": self.joint_time_ns,
               "loads_time_ns": self.loads_time_ns}
        for loc in LOCATIONS:
            out[f"acceleration_{loc}"] = self.acceleration[loc]
            out[f"angular_velocity_{loc}"] = self.angular_velocity[loc]
            out[f"orientation_{loc}"] = self.orientation[loc]
        for name in ("q", "qd", "drive_effort", "friction", "friction_coefficient", "reaction_force", "reaction_moment",
                     "base_support_force", "seat_support_force"):
            out[name] = getattr(self, name)
        return out

    def summary(self) -> dict:
        """JSON-able summary: case, rates, run statistics, per-location acceleration RMS and peak."""
        accel = {
            loc: {"rms": np.sqrt(np.mean(a ** 2, axis=0)).tolist(), "peak": np.abs(a).max(axis=0).tolist()}
            for loc, a in self.acceleration.items()
        }
        return {
            "schema": "crane_twin.simulate/1",
            "case": self.case,
            "duration_s": self.duration_s,
            "accel_rate_hz": self.accel_rate_hz,
            "joint_rate_hz": self.joint_rate_hz,
            "loads_rate_hz": self.loads_rate_hz,
            "coordinate_names": list(COORDINATE_NAMES),
            "drive_names": list(DRIVE_NAMES),
            "locations": list(LOCATIONS),
            "acceleration_axes": "ISO 2631-1 x fore-aft, y lateral, z vertical; dynamic (gravity excluded) [m/s^2]",
            "acceleration": accel,
            "max_friction_coefficient": np.abs(self.friction_coefficient).max(axis=0).tolist(),
            "loads_frames": "reaction_force/moment [N, N*m]: the wrench link (c,i) receives from link (c,i-1) at "
                            "its joint, frame (c,i) axes (crane/<link> of /tf); support forces [N] in world axes",
            "max_joint_force": np.linalg.norm(self.reaction_force, axis=2).max(axis=0).tolist()
            if len(self.reaction_force) else [],
            "max_joint_moment": np.linalg.norm(self.reaction_moment, axis=2).max(axis=0).tolist()
            if len(self.reaction_moment) else [],
            "final_q": self.q[-1].tolist() if len(self.q) else [],
            **self.stats,
        }


def simulate(params, case, duration_s=RUN_DURATION_S, accel_decimation=10, joint_decimation=100, progress=None,
             block_steps=2000, step_ns=DT_NS, loads_decimation=LOADS_DECIMATION,
             support_forces=True) -> SimulationResult:
    """Run one case in-process with the simulator node's pieces.

    The cycle's knots (:func:`crane_twin.cycle.operating_cycle`) feed a
    :class:`~crane_twin.setpoints.SetpointInterpolator`, sampled at half steps
    for :meth:`Simulator.advance`; outputs pass through :class:`Decimator`.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    duration_s : float
        Simulated time [s] (the paper's indices use the first 13 s).
    accel_decimation, joint_decimation, loads_decimation : int
        Divisors of the 10 kHz default step rate for the acceleration, joint
        and loads streams: the output periods are ``DT_NS * decimation``
        whatever the step.
    progress : callable(t_s, duration_s), optional
        Called after every block.
    block_steps : int
        Steps per ``advance`` call (results do not depend on it).
    step_ns : int
        RK4 step [ns], default :data:`DT_NS` (1e-4 s). With another step the
        output rates and instants stay the same: the decimation factors become
        ``DT_NS * decimation / step_ns`` and each anti-alias filter is designed
        for that factor, i.e. for the new input rate (the same cut-off in Hz).
        It must be even and divide the output periods (:func:`check_step`).
    support_forces : bool
        Compute the base and seat support forces from the joint stream
        (~0.3 ms of numpy per joint sample); False leaves them empty (n, 0, 3),
        for callers that do not use them (design studies).

    Raises
    ------
    ConfigError
        A step that does not fit the output periods.
    """
    accel_period_ns, joint_period_ns = DT_NS * int(accel_decimation), DT_NS * int(joint_decimation)
    loads_period_ns = DT_NS * int(loads_decimation)
    step_ns = check_step(step_ns, accel_period_ns, joint_period_ns, loads_period_ns)
    step_s = step_ns * 1e-9
    accel_factor, joint_factor = accel_period_ns // step_ns, joint_period_ns // step_ns
    loads_factor = loads_period_ns // step_ns
    wall0 = time.perf_counter()
    sim = Simulator(params, case, step_ns=step_ns)
    setup_s = time.perf_counter() - wall0
    interp = sim.trajectory.interpolator()
    n_total = int(round(duration_s * 1e9 / step_ns))
    dec_acc = Decimator(accel_factor, 24)
    dec_joint = Decimator(joint_factor, 19 + 19 + 5 + 7 + 7)
    dec_loads = Decimator(loads_factor, 21 + 21)
    acc_parts, quat_parts, joint_parts, loads_parts = [], [], [], []
    done = 0
    half = step_ns // 2
    wall1 = time.perf_counter()
    cpu1 = time.process_time()
    while done < n_total:
        n = min(block_steps, n_total - done)
        t = sim.time_ns + half * np.arange(2 * n + 1, dtype=np.int64)
        pos, vel = interp.sample(t)
        block = sim.advance(pos, vel)
        acc = np.concatenate([block.acceleration[loc] for loc in LOCATIONS]
                             + [block.angular_velocity[loc] for loc in LOCATIONS], axis=1)
        acc_parts.append(dec_acc.process(acc))
        # orientation is sampled (not filtered) at the same instants as the decimated streams
        steps = (done + np.arange(1, n + 1))
        pick = steps % accel_factor == 0
        quat_parts.append(np.concatenate([block.orientation[loc][pick] for loc in LOCATIONS], axis=1))
        joint = np.concatenate([block.q, block.qd, block.drive_effort, block.friction, block.friction_coefficient],
                               axis=1)
        joint_parts.append(dec_joint.process(joint))
        loads_parts.append(dec_loads.process(np.concatenate([block.reaction_force.reshape(n, 21),
                                                             block.reaction_moment.reshape(n, 21)], axis=1)))
        done += n
        if progress is not None:
            progress(done * step_s, n_total * step_s)
    wall = time.perf_counter() - wall1
    cpu = time.process_time() - cpu1
    acc = np.concatenate(acc_parts)
    quat = np.concatenate(quat_parts)
    joint = np.concatenate(joint_parts)
    loads = np.concatenate(loads_parts)
    acc_t = accel_period_ns * np.arange(1, acc.shape[0] + 1, dtype=np.int64)
    joint_t = joint_period_ns * np.arange(1, joint.shape[0] + 1, dtype=np.int64)
    loads_t = loads_period_ns * np.arange(1, loads.shape[0] + 1, dtype=np.int64)
    cols = np.cumsum([0, 19, 19, 5, 7, 7])
    part = [joint[:, cols[i]:cols[i + 1]] for i in range(5)]
    if support_forces:
        base_force, seat_force = sim.support_force_history(part[0], part[1])
    else:
        base_force, seat_force = np.zeros((joint.shape[0], 0, 3)), np.zeros((joint.shape[0], 0, 3))
    stats = {
        "setup_s": setup_s,
        "wall_s": wall,
        "real_time_factor": (n_total * step_s) / wall if wall > 0 else None,
        "cpu_s": cpu,
        "real_time_factor_cpu": (n_total * step_s) / cpu if cpu > 0 else None,
        "equilibrium_residual": sim.equilibrium_residual,
        "friction_loop_max_iterations": int(sim.stats[0]),
        "friction_loop_max_relative_change": float(sim.stats[1]),
        "friction_loop_mean_iterations": float(sim.stats[3] / max(sim.stats[2], 1)),
        "derivative_evaluations": int(sim.stats[2]),
        "step_s": step_s,
    }
    return SimulationResult(
        case=sim.case.name, duration_s=n_total * step_s, accel_rate_hz=1e9 / accel_period_ns,
        joint_rate_hz=1e9 / joint_period_ns, accel_time_ns=acc_t,
        acceleration={loc: acc[:, 3 * k:3 * k + 3] for k, loc in enumerate(LOCATIONS)},
        angular_velocity={loc: acc[:, 12 + 3 * k:15 + 3 * k] for k, loc in enumerate(LOCATIONS)},
        orientation={loc: quat[:, 4 * k:4 * k + 4] for k, loc in enumerate(LOCATIONS)},
        joint_time_ns=joint_t, q=part[0], qd=part[1], drive_effort=part[2], friction=part[3],
        friction_coefficient=part[4], loads_rate_hz=1e9 / loads_period_ns, loads_time_ns=loads_t,
        reaction_force=loads[:, :21].reshape(-1, 7, 3), reaction_moment=loads[:, 21:].reshape(-1, 7, 3),
        base_support_force=base_force, seat_support_force=seat_force, stats=stats,
    )
