"""A scripted pick-and-place expert for LIBERO, from privileged object poses (issue 19 item 4).

It drives the arm by LIBERO's 7-D OSC action (position deltas in [-1, 1], no rotation, gripper
-1 open / +1 close) through phases toward targets computed from the simulator's state: the
object's position and its geometry's vertical extent, and the target container's:

1. above: the object's xy, ``approach`` above the grasp height, gripper open, the fingers turned
   (about the vertical) to close across the object's narrower side;
2. descend to the grasp height (its geometry's top less ``grasp_depth``, never below a floor
   clearance), then close for ``close_steps``;
3. lift by ``lift`` and carry above the container, ``drop_height`` over its rim;
4. open for ``open_steps``; done when the task's predicate holds (the env's ``done``).

Shape legend: none (3-vectors in the world frame, metres).
"""

from __future__ import annotations

import dataclasses

import numpy as np

PICK_PLACE_TEMPLATE = ("pick up the ", " and place it in the ")


@dataclasses.dataclass
class LiberoExpertConfig:
    gain: float = 10.0  # action per metre of position error (clipped to [-1, 1])
    approach: float = 0.10  # m above the grasp point before descending
    grasp_depth: float = 0.03  # m below the object's top where the fingers close
    floor_clearance: float = 0.012  # m above the object's bottom, at least
    close_steps: int = 15
    lift: float = 0.15  # m above the grasp point before carrying
    drop_height: float = 0.10  # m above the container's top before opening
    open_steps: int = 10
    tolerance: float = 0.01  # m: a waypoint counts as reached
    max_phase_steps: int = 120  # a waypoint not reached by then is given up (the next phase starts)
    yaw_gain: float = 2.0  # rotation action per radian of yaw error (clipped to [-1, 1])
    yaw_ratio: float = 1.2  # align the fingers only when one horizontal side is this much longer


def body_extent(sim, body_name: str) -> tuple[float, float]:
    """(lowest, highest) world z of the collision and visual geoms of a body and its children."""
    model, data = sim.model, sim.data
    root = model.body_name2id(body_name)
    bodies = {root}
    for b in range(model.nbody):  # children: parent chain reaches root
        p = b
        while p not in (0, root) and p != model.body_parentid[p]:
            p = model.body_parentid[p]
        if p == root:
            bodies.add(b)
    lo, hi = np.inf, -np.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] not in bodies:
            continue
        centre = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ model.geom_aabb[g][:3]
        half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_aabb[g][3:]
        lo, hi = min(lo, centre[2] - half[2]), max(hi, centre[2] + half[2])
    return float(lo), float(hi)


def narrow_axis(sim, body_name: str, ratio: float) -> np.ndarray | None:
    """World xy direction of a body's narrower horizontal side (its local x or y axis), or None when
    its two sides are within ``ratio`` of each other (a can, a bottle: any grasp direction)."""
    model, data = sim.model, sim.data
    b = model.body_name2id(body_name)
    rb = data.body_xmat[b].reshape(3, 3)
    ext = np.zeros(3)
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != b or model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        local = rb.T @ data.geom_xmat[g].reshape(3, 3)  # the geom's axes in the body frame
        ext = np.maximum(ext, np.abs(local) @ model.geom_aabb[g][3:] + np.abs(rb.T @ (data.geom_xpos[g] - data.body_xpos[b])))
    if max(ext[0], ext[1]) < ratio * min(ext[0], ext[1]):
        return None
    axis = rb[:, 0] if ext[0] < ext[1] else rb[:, 1]
    return axis[:2] / max(np.linalg.norm(axis[:2]), 1e-9)


def _finger_axis(quat_xyzw: np.ndarray) -> np.ndarray:
    """World xy direction the Panda's fingers close along (the end effector's local y axis)."""
    x, y, z, w = quat_xyzw
    col_y = np.array([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)])
    return col_y[:2] / max(np.linalg.norm(col_y[:2]), 1e-9)


class LiberoPickPlaceExpert:
    """The expert for one episode of a pick-X-place-in-Y task: ``act(obs)`` -> (7,) action."""

    def __init__(self, env, cfg: LiberoExpertConfig | None = None):
        self.cfg = cfg or LiberoExpertConfig()
        inner = getattr(env, "env", env)
        self.sim = inner.sim
        names = list(inner.obj_of_interest)
        if len(names) != 2:
            raise ValueError(f"the pick-and-place expert needs an object and a container, the task names {names}")
        self.obj, self.container = names
        missing = [n for n in names if n not in inner.objects_dict]
        if missing:  # e.g. libero_goal's "put the bowl on the stove": a region of a fixture, not an object
            raise ValueError(f"the pick-and-place expert carries an object into an object; {missing} of {names} "
                             "are not objects of the scene (regions or fixtures)")  # fmt: skip
        self.obj_body = inner.objects_dict[self.obj].root_body
        self.container_body = inner.objects_dict[self.container].root_body
        self.phase, self.t = "above", 0
        self.grasp_z = None
        self.axis = narrow_axis(self.sim, self.obj_body, self.cfg.yaw_ratio)

    def _targets(self, obs: dict) -> tuple[np.ndarray, float]:
        c = self.cfg
        obj = np.asarray(obs[f"{self.obj}_pos"], dtype=np.float64)
        if self.grasp_z is None or self.phase in ("above", "descend"):
            lo, hi = body_extent(self.sim, self.obj_body)
            self.grasp_z = max(hi - c.grasp_depth, lo + c.floor_clearance)
        grasp = np.array([obj[0], obj[1], self.grasp_z])
        box = np.asarray(obs[f"{self.container}_pos"], dtype=np.float64)
        _, box_top = body_extent(self.sim, self.container_body)
        if self.phase == "above":
            return grasp + [0, 0, c.approach], -1.0
        if self.phase in ("descend", "close"):
            return grasp if self.phase == "descend" else self.hold, -1.0 if self.phase == "descend" else 1.0
        if self.phase == "lift":
            return self.hold + [0, 0, c.lift], 1.0
        carry_z = max(self.hold[2] + c.lift, box_top + c.drop_height + (self.grasp_z - body_extent(self.sim, self.obj_body)[0]))
        if self.phase == "carry":
            return np.array([box[0], box[1], carry_z]), 1.0
        return np.array([box[0], box[1], carry_z]), -1.0  # release

    def act(self, obs: dict) -> np.ndarray:
        c = self.cfg
        eef = np.asarray(obs["robot0_eef_pos"], dtype=np.float64)
        target, grip = self._targets(obs)
        reached = np.linalg.norm(target - eef) < c.tolerance
        self.t += 1
        timed_out = self.t >= c.max_phase_steps
        if self.phase == "above" and (reached or timed_out):
            self._next("descend")
        elif self.phase == "descend" and (reached or timed_out):
            self.hold = eef.copy()
            self._next("close")
        elif self.phase == "close" and self.t >= c.close_steps:
            self._next("lift")
        elif self.phase == "lift" and (reached or timed_out):
            self._next("carry")
        elif self.phase == "carry" and (reached or timed_out):
            self._next("release")
        target, grip = self._targets(obs)
        action = np.zeros(7)
        action[:3] = np.clip(c.gain * (target - eef), -1.0, 1.0)
        if self.axis is not None and self.phase in ("above", "descend"):  # fingers across the narrow side
            f = _finger_axis(np.asarray(obs["robot0_eef_quat"], dtype=np.float64))
            err = np.arctan2(f[0] * self.axis[1] - f[1] * self.axis[0], f @ self.axis)
            err = (err + np.pi / 2) % np.pi - np.pi / 2  # the fingers are symmetric: modulo 180 degrees
            action[5] = np.clip(c.yaw_gain * err, -1.0, 1.0)
        action[6] = grip
        return action

    def _next(self, phase: str) -> None:
        self.phase, self.t = phase, 0
