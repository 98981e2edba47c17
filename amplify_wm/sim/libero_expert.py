"""A scripted pick-and-place expert for LIBERO, from privileged object poses.

It drives the arm by LIBERO's 7-D OSC action (position deltas in [-1, 1], no rotation, gripper
-1 open / +1 close) through phases toward targets computed from the simulator's state: the
object's position and its geometry's vertical extent, and the target container's:

1. above: the object's xy, ``approach`` above the grasp height, gripper open, the fingers turned
   (about the vertical) to close across the object's narrower side. A hollow object (a bowl: a
   vertical ray down its middle meets it more than ``hollow_depth`` below its top) is taken by its
   wall instead, the fingers turned to close radially there, so one finger goes inside and one
   outside. Where the wall is pinched is measured by rays down each side (again when the descent
   starts, the object settled): the fingertips ``pinch_depth`` below the rim on that side, the
   hand's centre midway through the wall's thickness at that height (a bowl's wall slopes into its
   floor: pinched lower or further in, the inner finger pressed on the slope and tipped the bowl
   out of the grasp). The side is chosen by clearance (``_free_side``): under the outer finger
   every obstacle below the fingertips, under the rest of the hand's housing below its bottom;
   the carry steers the object's own middle, measured as it hangs, over the container's, and then
   lowers it until its bottom is ``hollow_drop_height`` over the container's top (dropped from the
   carry's height, a bowl bounced off the plate); where the arm stops short of the carry's or the
   lowering's target (the hand moved under ``stall_distance`` in ``stall_steps``), that phase ends
   there rather than waiting out ``max_phase_steps``;
2. descend to the grasp height (its geometry's top less ``grasp_depth``, never below a floor
   clearance; for a hollow object, the fingertips at the pinch height), then close for ``close_steps``;
3. lift by ``lift`` and carry above the container, ``drop_height`` over its rim; a hollow object
   whose wall slips out of the fingers in the lift (their gap under ``empty_grip``) is let go and
   taken again from another side, at most ``regrasps`` times;
4. open for ``open_steps``; done when the task's predicate holds (the env's ``done``).

Shape legend: none (3-vectors in the world frame, metres).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np


def _section(bddl: str, name: str) -> str:
    """The text of a BDDL section ``(:name ...)``, its parentheses balanced ('' when absent)."""
    start = bddl.find(f"(:{name}")
    if start < 0:
        return ""
    depth = 0
    for end in range(start, len(bddl)):
        depth += {"(": 1, ")": -1}.get(bddl[end], 0)
        if depth == 0:
            return bddl[start + len(name) + 2 : end]
    return bddl[start + len(name) + 2 :]


def pick_place_problem(bddl: str) -> str | None:
    """Why the expert cannot do a task, from its BDDL problem text, or None when it can: its goal must
    be one ``(On X Y)`` or ``(In X Y...)`` and its two objects of interest objects of the scene (not a
    fixture's region, as libero_goal's "put the bowl on the stove")."""
    goal = _section(bddl, "goal")
    predicates = [p for p in re.findall(r"\(\s*(\w+)", goal) if p.lower() != "and"]
    if [p.lower() for p in predicates] not in (["on"], ["in"]):
        return f"its goal is {' '.join(goal.split())}, not one object on or in another"
    objects = set()
    for line in _section(bddl, "objects").splitlines():  # "name1 name2 - type"
        objects.update(line.split(" - ")[0].split())
    interest = _section(bddl, "obj_of_interest").split()
    if len(interest) != 2 or not set(interest) <= objects:
        return f"its objects of interest {interest} are not two objects of the scene (regions or fixtures)"
    return None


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
    empty_grip: float = 0.002  # m between the closed fingers, at most: they hold nothing (a hollow object slipped)
    regrasps: int = 2  # a hollow object that slipped out in the lift is taken again, by another side, this often
    tolerance: float = 0.01  # m: a waypoint counts as reached
    max_phase_steps: int = 120  # a waypoint not reached by then is given up (the next phase starts)
    yaw_gain: float = 2.0  # rotation action per radian of yaw error (clipped to [-1, 1])
    yaw_ratio: float = 1.2  # align the fingers only when one horizontal side is this much longer
    hollow_depth: float = 0.02  # m: a ray down the middle meeting the object this far below its top = hollow
    pinch_depth: float = 0.03  # m below a hollow object's top where the fingertips pinch its wall
    finger_reach: float = 0.045  # m from the hand's centre to its outer finger, open (a Panda opens 8 cm)
    finger_half_width: float = 0.012  # m: half the finger's width, across the closing direction
    # The Panda hand's collision box, measured about the end effector's site (robosuite 1.4's
    # gripper0_hand_collision): 10.4 cm along the closing direction, 3.4 cm across, its bottom 2.2 cm up.
    hand_reach: float = 0.11  # m from the hand's centre to the end of its housing, along the closing direction
    hand_half_width: float = 0.035  # m: the housing's half width, across the closing direction
    hand_bottom: float = 0.022  # m from the end effector's site up to the housing's bottom
    clearance: float = 0.02  # m: a wall side whose obstacles all lie this far below the finger and housing is free
    side_tolerance: float = 0.003  # m: without a free side, sides this close to the most clearance count as equal
    stall_steps: int = 10  # a hollow object's carry or lowering ends once the hand moved
    stall_distance: float = 0.002  # less than this (m) in this many steps: it stopped short of the target
    hollow_drop_height: float = (
        0.03  # m from the container's top up to a hollow object's bottom, lowered to before release
    )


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


def _collision_geoms(model, body: int) -> list[int]:
    return [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == body and not (model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0)
    ]


def half_extents(sim, body_name: str) -> tuple[np.ndarray, np.ndarray]:
    """((3,) half extents of a body's collision geoms along its own axes, about its origin; (3, 3) its world axes)."""
    model, data = sim.model, sim.data
    b = model.body_name2id(body_name)
    rb = data.body_xmat[b].reshape(3, 3)
    ext = np.zeros(3)
    for g in _collision_geoms(model, b):
        local = rb.T @ data.geom_xmat[g].reshape(3, 3)  # the geom's axes in the body frame
        ext = np.maximum(
            ext, np.abs(local) @ model.geom_aabb[g][3:] + np.abs(rb.T @ (data.geom_xpos[g] - data.body_xpos[b]))
        )
    return ext, rb


def narrow_axis(sim, body_name: str, ratio: float) -> np.ndarray | None:
    """World xy direction of a body's narrower horizontal side (its local x or y axis), or None when
    its two sides are within ``ratio`` of each other (a can, a bottle: any grasp direction)."""
    ext, rb = half_extents(sim, body_name)
    if max(ext[0], ext[1]) < ratio * min(ext[0], ext[1]):
        return None
    axis = rb[:, 0] if ext[0] < ext[1] else rb[:, 1]
    return axis[:2] / max(np.linalg.norm(axis[:2]), 1e-9)


def _ray_down(sim, point: np.ndarray, exclude_body: int = -1) -> tuple[float, int]:
    """(z of the first geom a vertical ray down from ``point`` meets, or -inf; that geom's body, or -1),
    looking through ``exclude_body``. robosuite's MjSim wraps mujoco's own model and data."""
    import mujoco

    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(
        sim.model._model, sim.data._data, point, np.array([0.0, 0.0, -1.0]), None, 1, exclude_body, geom
    )
    return (point[2] - dist, int(sim.model.geom_bodyid[geom[0]])) if dist >= 0 else (-np.inf, -1)


def _own_surface(sim, body: int, xy: np.ndarray, top: float, low: float) -> float:
    """z where a vertical ray down at ``xy`` first meets one of the body's own geoms (other bodies'
    geoms on the way are looked through), or -inf when it passes below ``low`` without."""
    point = np.array([xy[0], xy[1], top + 0.05])
    while True:
        z, hit = _ray_down(sim, point)
        if z < low:
            return -np.inf
        if hit == body:
            return float(z)
        point = np.array([xy[0], xy[1], z - 1e-6])


def hollow_depth(sim, body_name: str) -> float:
    """How far below the body's top a vertical ray down through its origin first meets one of its
    own geoms (about 0 for a solid top; a bowl's inner floor lies deeper; its whole height when the
    ray misses it)."""
    b = sim.model.body_name2id(body_name)
    low, top = body_extent(sim, body_name)
    return float(top - max(_own_surface(sim, b, sim.data.body_xpos[b][:2], top, low), low))


def pinch_point(
    sim, body_name: str, centre: np.ndarray, side: np.ndarray, depth: float, step: float = 0.001
) -> tuple[float, float]:
    """(radius, z): where the fingertips pinch a hollow body's wall on the xy direction ``side`` from
    ``centre``: ``depth`` below the wall's top on that side (a bowl tipped on a ramekin has its rim
    higher on one side than the other), the hand's centre midway between where its inner surface
    rises to that height and where its outer surface ends (rays down every ``step``)."""
    b = sim.model.body_name2id(body_name)
    low, top = body_extent(sim, body_name)
    reach = 1.5 * float(max(half_extents(sim, body_name)[0][:2])) + 2 * step
    radii = np.arange(0.0, reach, step)
    surface = np.array([_own_surface(sim, b, centre[:2] + r * side[:2], top, low) for r in radii])
    if not np.isfinite(surface).any():
        raise ValueError(f"no geom of {body_name!r} lies along {side[:2]} from {centre[:2]}")
    z = float(surface.max()) - depth
    wall = surface >= z
    inner = int(np.argmax(wall))
    outer = inner + int(np.argmin(wall[inner:])) if not wall[inner:].all() else len(radii)
    return float((radii[inner] + radii[outer - 1]) / 2), z


def _robot_bodies(sim) -> set[int]:
    """The robot's bodies (robosuite names them ``robot0_*``, ``gripper0_*``, ``mount0_*``)."""
    names = ((b, sim.model.body_id2name(b) or "") for b in range(sim.model.nbody))
    return {b for b, n in names if n.startswith(("robot", "gripper", "mount"))}


def _obstacle_z(sim, xy: np.ndarray, start: float, skip: set[int]) -> float:
    """z of the highest geom under ``xy`` below ``start``, looking through the bodies in ``skip``, or -inf."""
    point = np.array([xy[0], xy[1], start])
    while True:
        z, hit = _ray_down(sim, point)
        if hit not in skip:
            return float(z)
        point = np.array([xy[0], xy[1], z - 1e-6])


def fingertips_z(sim) -> float:
    """The lowest world z of the gripper's finger geoms (bodies named ``*finger*``), or -inf without
    any (then the end effector's site stands for its fingertips)."""
    names = [sim.model.body_id2name(b) or "" for b in range(sim.model.nbody)]
    fingers = [n for n in names if "finger" in n]
    return min((body_extent(sim, f)[0] for f in fingers), default=-np.inf)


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
            raise ValueError(
                f"the pick-and-place expert carries an object into an object; {missing} of {names} "
                "are not objects of the scene (regions or fixtures)"
            )
        self.obj_body = inner.objects_dict[self.obj].root_body
        self.container_body = inner.objects_dict[self.container].root_body
        self.phase, self.t = "above", 0
        self.grasp_z = None
        self.axis = narrow_axis(self.sim, self.obj_body, self.cfg.yaw_ratio)
        # A hollow object is pinched at its wall: the side (_free_side), the grasp point's offset from
        # its middle (pinch_radius) and the fingers' axis are set at the first action.
        self.hollow = hollow_depth(self.sim, self.obj_body) > self.cfg.hollow_depth
        self.radius = float(min(half_extents(self.sim, self.obj_body)[0][:2])) if self.hollow else 0.0  # outer
        if self.hollow:
            self.axis = None  # the fingers close radially, along the side chosen then
        self.offset = np.zeros(3)
        self.finger_drop = 0.0  # m from the end effector's site down to the fingertips (set at the first action)
        self.pinch_z = -np.inf  # a hollow object's: the fingertips' height at its wall (_pinch)
        self.carry_target = None  # the hand's last carry target, held while it opens
        self.tried = []  # a hollow object's wall sides taken so far (a regrasp takes another)
        self.trace = []  # the hand's positions in the current phase, the last stall_steps

    def _targets(self, obs: dict) -> tuple[np.ndarray, float]:
        c = self.cfg
        obj = np.asarray(obs[f"{self.obj}_pos"], dtype=np.float64)
        if self.grasp_z is None or self.phase in ("above", "descend"):
            lo, hi = body_extent(self.sim, self.obj_body)
            if self.hollow:  # the fingertips at the pinch height (pinch_point)
                self.grasp_z = self.pinch_z + self.finger_drop
            else:
                self.grasp_z = max(hi - c.grasp_depth, lo + c.floor_clearance)
        grasp = np.array([obj[0], obj[1], self.grasp_z]) + self.offset
        box = np.asarray(obs[f"{self.container}_pos"], dtype=np.float64) + self.offset  # the object's middle over it
        _, box_top = body_extent(self.sim, self.container_body)
        if self.phase == "above":
            return grasp + [0, 0, c.approach], -1.0
        if self.phase in ("descend", "close"):
            return grasp if self.phase == "descend" else self.hold, -1.0 if self.phase == "descend" else 1.0
        if self.phase == "lift":
            return self.hold + [0, 0, c.lift], 1.0
        if self.phase == "reopen":
            return np.asarray(obs["robot0_eef_pos"], dtype=np.float64), -1.0
        if self.phase in ("lower", "release") and self.hollow:  # over where the carry ended: lowered, then let go
            return self.carry_target, 1.0 if self.phase == "lower" else -1.0
        carry_z = max(
            self.hold[2] + c.lift, box_top + c.drop_height + (self.grasp_z - body_extent(self.sim, self.obj_body)[0])
        )
        if self.hollow:  # the object's middle as it hangs, not as it was gripped (it turns and slides in the grasp)
            box = box - self.offset + np.asarray(obs["robot0_eef_pos"], dtype=np.float64) - obj
        self.carry_target = np.array([box[0], box[1], carry_z])
        return (
            self.carry_target,
            1.0 if self.phase == "carry" else -1.0,
        )  # a solid object is released over the container

    def act(self, obs: dict) -> np.ndarray:
        c = self.cfg
        eef = np.asarray(obs["robot0_eef_pos"], dtype=np.float64)
        if self.hollow and self.phase == "above" and self.t == 0:  # the wall between the fingers, on its free side
            centre = np.asarray(obs[f"{self.obj}_pos"], dtype=np.float64)
            fingers = _finger_axis(np.asarray(obs["robot0_eef_quat"], dtype=np.float64))
            if not self.tried:  # the fingers open, as at the start
                tips = fingertips_z(self.sim)
                self.finger_drop = float(eef[2]) - tips if np.isfinite(tips) else 0.0
            self.axis = self._free_side(centre, fingers, float(eef[2]))
            self.tried.append(self.axis)
            self._pinch(centre)
        target, grip = self._targets(obs)
        reached = np.linalg.norm(target - eef) < c.tolerance
        self.t += 1
        timed_out = self.t >= c.max_phase_steps
        self.trace = [*self.trace[-c.stall_steps + 1 :], eef]
        if self.hollow and self.phase in ("carry", "lower") and self.t >= c.stall_steps:  # the arm stopped short
            timed_out |= bool(np.linalg.norm(eef - self.trace[0]) < c.stall_distance)
        self._advance(obs, eef, target, reached or timed_out, timed_out)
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

    def _advance(self, obs: dict, eef: np.ndarray, target: np.ndarray, done: bool, timed_out: bool) -> None:
        """The next phase, once this one is ``done`` (its target reached, or out of time)."""
        c = self.cfg
        if self.phase == "above" and done:
            self._next("descend")
            if self.hollow:  # the wall measured again where the object has settled (it may still fall at the start)
                self._pinch(np.asarray(obs[f"{self.obj}_pos"], dtype=np.float64))
        elif self.phase == "descend" and done:
            # A wall is pinched where measured, not a tolerance above.
            self.hold = target.copy() if self.hollow else eef.copy()
            self._next("close")
        elif self.phase == "close" and self.t >= c.close_steps:
            self._next("lift")
        elif (
            self.phase == "lift"
            and self.hollow
            and self.t > c.close_steps
            and len(self.tried) <= c.regrasps
            and (obs["robot0_gripper_qpos"][0] - obs["robot0_gripper_qpos"][1] < c.empty_grip)
        ):
            self._next("reopen")  # the wall slipped out of the fingers: open, then another side
        elif self.phase == "reopen" and self.t >= c.open_steps:
            self._next("above")
        elif self.phase == "lift" and done:
            self._next("carry")
        elif self.phase == "carry" and done and self.hollow:
            # Its bottom hollow_drop_height over the container's top.
            lo, _ = body_extent(self.sim, self.obj_body)
            _, box_top = body_extent(self.sim, self.container_body)
            self.carry_target = np.array([*self.carry_target[:2], box_top + c.hollow_drop_height + float(eef[2]) - lo])
            self._next("lower")
        elif (self.phase == "carry" and done) or (
            self.phase == "lower" and (abs(target[2] - eef[2]) < c.tolerance or timed_out)
        ):
            self._next("release")

    def _pinch(self, centre: np.ndarray) -> None:
        """The grasp point's offset from a hollow object's middle and the fingertips' height, along ``axis``."""
        radius, self.pinch_z = pinch_point(self.sim, self.obj_body, centre, self.axis, self.cfg.pinch_depth)
        self.offset = np.array([*(radius * self.axis), 0.0])

    def _free_side(self, centre: np.ndarray, fingers: np.ndarray, hand_z: float) -> np.ndarray:
        """The xy direction from a hollow object's middle to the point of its wall to pinch, of 12
        directions, not one tried before (a regrasp takes another): one with clearance. With the hand
        at that side's pinch point (``pinch_point``), every obstacle under the outer finger's
        footprint must lie ``clearance`` below the fingertips, and every one under the rest of the
        housing (10 cm along the closing direction each way) that far below the housing's bottom: a
        cabinet's top beside a bowl stopped the housing above the grasp, and the same top over a
        drawer stopped the outer finger. Of the free sides, the least wrist turn; without one, the
        most clearance (within ``side_tolerance``). The fingers are then turned to close along it.
        The rays start at the hand's height, at least, and look through the robot."""
        c = self.cfg
        body = self.sim.model.body_name2id(self.obj_body)
        skip = {body} | _robot_bodies(self.sim)
        _, top = body_extent(self.sim, self.obj_body)
        start = max(top + 0.1, hand_z)
        base = np.arctan2(fingers[1], fingers[0])
        options = []
        for k in range(12):
            angle = base + k * np.pi / 6
            side, across = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
            radius, pinch_z = pinch_point(self.sim, self.obj_body, centre, side, c.pinch_depth)
            hand = centre[:2] + radius * side

            def highest(along, lateral):
                return max(
                    _obstacle_z(self.sim, hand + a * side + w * across, start, skip) for a in along for w in lateral
                )

            finger = highest(
                np.linspace(0.5, 1.25, 4) * c.finger_reach, (-c.finger_half_width, 0.0, c.finger_half_width)
            )
            housing = highest(
                np.arange(-c.hand_reach, c.hand_reach + 1e-9, 0.01), (-c.hand_half_width, 0.0, c.hand_half_width)
            )
            room = min(pinch_z - finger, pinch_z + self.finger_drop + c.hand_bottom - housing)
            turn = abs((k * np.pi / 6 + np.pi / 2) % np.pi - np.pi / 2)  # the fingers are symmetric
            if all(side @ t < np.cos(np.pi / 12) for t in self.tried):  # not a side that slipped already
                options.append((room, turn, side))
        most = max(r for r, _, _ in options)
        free = min(c.clearance, most - c.side_tolerance)
        return min((o for o in options if o[0] >= free), key=lambda o: o[1])[2]

    def _next(self, phase: str) -> None:
        self.phase, self.t, self.trace = phase, 0, []
