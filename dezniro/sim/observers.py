"""The trajectory logger: the observer that records every control tick (the video recorder is in video.py).

Per tick it copies MuJoCo's state vector (time, qpos, qvel, act, the solver's warm start, ctrl, mocap
poses) with one ``mj_getState`` call, the cheapest complete record there is, and the contact count MuJoCo had.
Right after the tick's constraint solve (``solved``) it keeps what the solve found for that state, when asked:
every contact's geoms (classified into the watched pairs after the run, all at once), their world positions,
their normal forces (read from ``efc_force`` as ``mj_contactForce`` decodes them), and the actuator forces.
These are the simulation's own, so with MuJoCo's sleeping on, contacts between two sleeping bodies (which
the simulation skips) are not there. World poses of sites and bodies depend on positions only, so
``arrays()`` recomputes them after the run, once, by setting each logged state on a scratch ``MjData`` and
calling ``mj_kinematics``: the same computation the loop's ``mj_step1`` made at that tick, bit for bit,
without its cost inside the loop. The final state, which no solve follows, is solved by ``mj_forward`` there
(the logged warm start makes the solver give the step's own forces).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.kinematics import quaternions
from dezniro.names import resolve

_T = mujoco.mjtState
# The fields we keep, in MuJoCo's own order within a state vector.
_FIELDS = (
    ("time", _T.mjSTATE_TIME),
    ("qpos", _T.mjSTATE_QPOS),
    ("qvel", _T.mjSTATE_QVEL),
    ("act", _T.mjSTATE_ACT),
    ("qacc_warmstart", _T.mjSTATE_WARMSTART),  # the constraint solver's warm start: needed for exact replay
    ("ctrl", _T.mjSTATE_CTRL),
    ("mocap_pos", _T.mjSTATE_MOCAP_POS),
    ("mocap_quat", _T.mjSTATE_MOCAP_QUAT),
)
STATE_SPEC = int(sum(int(bit) for _, bit in _FIELDS))


class TrajectoryLogger:
    """Records the full state at every control tick; derives site and body poses and contacts afterwards."""

    def __init__(
        self,
        sites: Sequence[str] = (),
        bodies: Sequence[str] = (),
        watch_contacts: dict[str, tuple[Sequence[int], Sequence[int]]] | None = None,
        actuator_forces: bool = False,
        contact_forces: bool = False,
        contact_positions: Sequence[str] = (),
    ) -> None:
        self.site_names = tuple(sites)
        self.body_names = tuple(bodies)
        self.watch_contacts = dict(watch_contacts or {})
        self.actuator_forces = actuator_forces
        self.contact_forces = contact_forces
        self.contact_positions = tuple(contact_positions)  # watched pairs whose every contact point is kept
        unknown = sorted(set(self.contact_positions) - set(self.watch_contacts))
        if unknown:
            raise ValueError(f"contact_positions: '{unknown[0]}' is not a watched contact pair")
        self.n = 0
        self.needs_solve = bool(self.watch_contacts) or actuator_forces  # else the final replay is all it needs

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        self._model = model
        self._site_ids = [resolve(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.site_names]
        self._body_ids = [resolve(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in self.body_names]
        self.states = np.zeros((n_ticks, mujoco.mj_stateSize(model, STATE_SPEC)))
        self._rows = list(self.states)  # row views made once, not per tick
        self._ncon = np.zeros(n_ticks, dtype=np.int32)  # the simulation's own contact count, read live
        self.n = 0
        self.n_solved = 0  # rows whose solve has been recorded
        self._derived: dict[str, NDArray[Any]] | None = None
        # what the solves found: ticks with contacts, and their contacts' geoms, positions and normal forces
        self._touching: list[int] = []
        self._geoms: list[NDArray[np.int32]] = []  # (contacts, 2) a tick
        self._points: list[NDArray[np.float64]] = []
        self._efc_address: list[NDArray[np.int32]] = []
        self._efc_force: list[NDArray[np.float64]] = []
        self._dims: list[NDArray[np.int32]] = []
        self._qfrc_actuator = np.zeros((n_ticks, model.nv)) if self.actuator_forces else None
        self._qfrc_rows = list(self._qfrc_actuator) if self._qfrc_actuator is not None else []
        self._elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._watch = bool(self.watch_contacts)

    def __call__(self, data: mujoco.MjData) -> None:
        mujoco.mj_getState(self._model, data, self._rows[self.n], STATE_SPEC)
        self._ncon[self.n] = data.ncon
        self.n += 1

    def solved(self, data: mujoco.MjData) -> None:
        """Keep what the solve of the last observed state found (see the module docstring)."""
        self._record(data, self.n - 1)

    def _record(self, data: mujoco.MjData, i: int) -> None:
        self.n_solved = i + 1
        if self._qfrc_actuator is not None:
            self._qfrc_rows[i][:] = data.qfrc_actuator
        if not (self._watch and data.ncon):
            return
        con = data.contact
        self._touching.append(i)
        self._geoms.append(con.geom.copy())
        if self.contact_positions:
            self._points.append(con.pos.copy())
        if self.contact_forces:  # the solver's rows, decoded into normal forces after the run
            self._efc_address.append(con.efc_address.copy())
            self._efc_force.append(data.efc_force.copy())
            if not self._elliptic:
                self._dims.append(con.dim.copy())

    def _normal_forces(self) -> NDArray[np.float64]:
        """Each recorded contact's normal force [N], as ``mj_contactForce``'s first component: an elliptic cone's
        first constraint row; the sum of a pyramid's 2 (dim − 1) edge rows (one row for a frictionless
        contact); 0 for a contact the solver excluded."""
        adr = np.concatenate(self._efc_address)
        if not any(len(f) for f in self._efc_force):  # every contact excluded from the solver (in its gap)
            return np.zeros(len(adr))
        offsets = np.cumsum([0] + [len(f) for f in self._efc_force[:-1]])
        start = adr + np.repeat(offsets, [len(a) for a in self._efc_address])
        efc = np.concatenate(self._efc_force)
        if self._elliptic:
            f = efc[np.where(adr >= 0, start, 0)]
        else:
            rows = np.maximum(1, 2 * (np.concatenate(self._dims) - 1))
            total = np.concatenate([[0.0], np.cumsum(efc)])
            f = total[np.where(adr >= 0, start + rows, 0)] - total[np.where(adr >= 0, start, 0)]
        return np.where(adr >= 0, f, 0.0)

    def field(self, name: str) -> NDArray[np.float64]:
        """One state field over time, e.g. ``field("qpos")`` of shape (n, nq)."""
        offset = 0
        for key, bit in _FIELDS:
            size = mujoco.mj_stateSize(self._model, bit)
            if key == name:
                out = self.states[: self.n, offset : offset + size]
                return out[:, 0] if key == "time" else out
            offset += size
        raise KeyError(name)

    @property
    def time(self) -> NDArray[np.float64]:
        return self.field("time")

    @property
    def qpos(self) -> NDArray[np.float64]:
        return self.field("qpos")

    def _derive(self) -> dict[str, NDArray[Any]]:
        if self._derived is not None:
            return self._derived
        model = self._model
        scratch = mujoco.MjData(model)
        n = self.n
        set_state, states = mujoco.mj_setState, self._rows
        for i in range(self.n_solved if self.needs_solve else n, n):  # the final state, which no solve followed
            set_state(model, scratch, states[i], STATE_SPEC)
            mujoco.mj_forward(model, scratch)
            self._record(scratch, i)
        # Whole arrays are copied per sample (a plain memcpy) and the named rows picked out afterwards:
        # per-sample fancy indexing costs more than the kinematics it replays.
        want_sites, want_bodies = bool(self._site_ids), bool(self._body_ids)
        ns, nb = (n if want_sites else 0), (n if want_bodies else 0)  # nothing to keep: empty, never indexed
        site_pos, site_mat = np.zeros((ns, model.nsite, 3)), np.zeros((ns, model.nsite, 9))
        body_pos, body_quat = np.zeros((nb, model.nbody, 3)), np.zeros((nb, model.nbody, 4))
        if want_sites or want_bodies:
            sx, sm, bx, bq = scratch.site_xpos, scratch.site_xmat, scratch.xpos, scratch.xquat
            kinematics = mujoco.mj_kinematics
            for i in range(n):
                set_state(model, scratch, states[i], STATE_SPEC)
                kinematics(model, scratch)
                if want_sites:
                    site_pos[i] = sx
                    site_mat[i] = sm
                if want_bodies:
                    body_pos[i] = bx
                    body_quat[i] = bq
        watched: dict[str, NDArray[Any]] = {name: np.zeros(n, dtype=np.int32) for name in self.watch_contacts}
        normal: dict[str, NDArray[Any]] = {}
        if self.contact_forces:
            normal = {name: np.zeros(n) for name in self.watch_contacts}
        located: dict[str, NDArray[Any]] = {}
        for name in self.contact_positions:
            located[f"contact_tick/{name}"] = np.zeros(0, dtype=np.int64)
            located[f"contact_pos/{name}"] = np.zeros((0, 3))
        if self._touching:
            tick = np.repeat(np.array(self._touching), [len(g) for g in self._geoms])
            g1, g2 = np.concatenate(self._geoms).T
            f_all = self._normal_forces() if self.contact_forces else None
            p_all = np.concatenate(self._points) if self._points else np.zeros((0, 3))
            for name, (group_a, group_b) in self.watch_contacts.items():
                in_a = np.zeros(model.ngeom, dtype=bool)
                in_b = np.zeros(model.ngeom, dtype=bool)
                in_a[list(group_a)] = True
                in_b[list(group_b)] = True
                hits = (in_a[g1] & in_b[g2]) | (in_b[g1] & in_a[g2])
                watched[name] = np.bincount(tick[hits], minlength=n).astype(np.int32)
                if f_all is not None:
                    normal[name] = np.bincount(tick[hits], weights=f_all[hits], minlength=n)
                if name in self.contact_positions:
                    located[f"contact_tick/{name}"] = tick[hits]
                    located[f"contact_pos/{name}"] = p_all[hits]
        empty3, empty4, empty9 = np.zeros((n, 0, 3)), np.zeros((n, 0, 4)), np.zeros((n, 0, 9))
        site_pos = site_pos[:, self._site_ids] if want_sites else empty3
        site_mat = site_mat[:, self._site_ids] if want_sites else empty9
        body_pos = body_pos[:, self._body_ids] if want_bodies else empty3
        body_quat = body_quat[:, self._body_ids] if want_bodies else empty4
        self._derived = {"site_pos": site_pos, "site_mat": site_mat, "body_pos": body_pos,
                         "body_quat": body_quat, "ncon": self._ncon[:n].copy(),
                         **{f"contacts/{k}": v for k, v in watched.items()},
                         **{f"contact_force/{k}": v for k, v in normal.items()}, **located}
        if self._qfrc_actuator is not None:
            self._derived["qfrc_actuator"] = self._qfrc_actuator[:n].copy()
        return self._derived

    def site_pos(self, name: str) -> NDArray[np.float64]:
        """World positions [m] of a logged site, shape (n, 3)."""
        return self._derive()["site_pos"][:, self.site_names.index(name)]

    def body_pos(self, name: str) -> NDArray[np.float64]:
        """World positions [m] of a logged body, shape (n, 3)."""
        return self._derive()["body_pos"][:, self.body_names.index(name)]

    def arrays(self) -> dict[str, NDArray[Any]]:
        """Everything recorded, keyed as in ``trajectory.npz``; quaternions are (w, x, y, z) like MuJoCo's."""
        derived = self._derive()
        out: dict[str, NDArray[Any]] = {
            key: self.field(key).copy() for key, _ in _FIELDS if key == "time" or self.field(key).shape[1]
        }
        out["ncon"] = derived["ncon"]
        for name in self.watch_contacts:
            out[f"contacts/{name}"] = derived[f"contacts/{name}"]
            if self.contact_forces:
                out[f"contact_force/{name}"] = derived[f"contact_force/{name}"]
        for name in self.contact_positions:  # every contact of the pair: its tick and world position [m]
            out[f"contact_tick/{name}"] = derived[f"contact_tick/{name}"]
            out[f"contact_pos/{name}"] = derived[f"contact_pos/{name}"]
        if self.actuator_forces:
            out["qfrc_actuator"] = derived["qfrc_actuator"]
        for k, name in enumerate(self.site_names):
            out[f"pos/{name}"] = derived["site_pos"][:, k]
            out[f"quat/{name}"] = quaternions.from_matrices(derived["site_mat"][:, k])
        for k, name in enumerate(self.body_names):
            out[f"pos/{name}"] = derived["body_pos"][:, k]
            out[f"quat/{name}"] = derived["body_quat"][:, k]
        return out
