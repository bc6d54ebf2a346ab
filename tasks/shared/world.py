"""The JACO grasp-and-stack world: its entities and one snapshot of its state per control step.

Every concept's state vector, reward, success and validity is a function of a `WorldState`. The
grasp-and-stack task exposes the whole snapshot in its observation, so a concept network can rebuild the
`WorldState` from that observation alone and feed each concept exactly what its own task fed it.
"""

import collections
from typing import NamedTuple

from dm_control.composer.observation import observable
from dm_control.entities.manipulators import kinova
import numpy as np

from tasks.shared import arena as arena_module
from tasks.shared import constants
from tasks.shared import props


class WorldState(NamedTuple):
    """What concepts read from the world after a control step. Positions in metres, world frame."""
    joint_pos: np.ndarray  # (9,) arm joints 1-6 then fingers 1-3, rad.
    joint_vel: np.ndarray  # (9,) rad/s.
    pinch_pos: np.ndarray  # (3,) the pinch site, where thumb and finger 3 meet.
    pinch_xmat: np.ndarray  # (9,) the pinch frame's rotation matrix, row-major.
    thumb_tip_pos: np.ndarray  # (3,) finger 1's tip, opposed to finger 3.
    finger_2_tip_pos: np.ndarray  # (3,)
    finger_3_tip_pos: np.ndarray  # (3,)
    prism_pos: np.ndarray  # (3,) centre of mass.
    prism_quat: np.ndarray  # (4,) w, x, y, z.
    prism_xmat: np.ndarray  # (9,) the prism frame's rotation matrix, row-major: x long, y across, z up.
    prism_bottom_pos: np.ndarray  # (3,) centre of the prism's bottom face.
    cube_pos: np.ndarray  # (3,)
    cube_quat: np.ndarray  # (4,)
    cube_xmat: np.ndarray  # (9,)
    cube_top_pos: np.ndarray  # (3,) centre of the cube's top face.
    contacts: np.ndarray  # (6,) 1.0 where in contact: prism-table, prism-cube, prism-hand, cube-hand,
    # prism-thumb, prism-finger 3 (the CONTACT_* indices).


WORLD_STATE_SIZES = collections.OrderedDict(
    joint_pos=9, joint_vel=9, pinch_pos=3, pinch_xmat=9, thumb_tip_pos=3, finger_2_tip_pos=3,
    finger_3_tip_pos=3, prism_pos=3, prism_quat=4, prism_xmat=9, prism_bottom_pos=3, cube_pos=3,
    cube_quat=4, cube_xmat=9,
    cube_top_pos=3, contacts=6)
(CONTACT_PRISM_TABLE, CONTACT_PRISM_CUBE, CONTACT_PRISM_HAND, CONTACT_CUBE_HAND, CONTACT_PRISM_THUMB,
 CONTACT_PRISM_FINGER_3) = range(6)

# Kinds of geom, for classifying contacts: the thumb (finger 1) and finger 3, the opposed pair, apart
# from the rest of the hand.
_OTHER, _TABLE, _PRISM, _CUBE, _HAND, _THUMB, _FINGER_3 = range(7)
_NUM_KINDS = 7
_ANY_HAND = (_HAND, _THUMB, _FINGER_3)
# Each contact flag: the kind pairs that raise it.
_CONTACT_PAIRS = (((_PRISM, _TABLE),), ((_PRISM, _CUBE),), tuple((_PRISM, h) for h in _ANY_HAND),
                  tuple((_CUBE, h) for h in _ANY_HAND), ((_PRISM, _THUMB),), ((_PRISM, _FINGER_3),))
_PAIR_CODE_LIST = tuple(frozenset(code for a, b in pairs for code in (a * _NUM_KINDS + b, b * _NUM_KINDS + a))
                        for pairs in _CONTACT_PAIRS)


WORLD_STATE_SIZE = sum(WORLD_STATE_SIZES.values())
WORLD_STATE_KEY = 'world_state'  # The full-task observation's entry holding the flat snapshot.
_SPLITS = np.cumsum(list(WORLD_STATE_SIZES.values()))[:-1]


def flatten_world_state(state: WorldState) -> np.ndarray:
    """The snapshot as one vector, its fields in `WORLD_STATE_SIZES` order."""
    return np.concatenate(state)


def unflatten_world_state(vector: np.ndarray) -> WorldState:
    vector = np.asarray(vector, dtype=np.float64)
    if vector.shape != (WORLD_STATE_SIZE,):
        raise ValueError(f'a flat world state has shape ({WORLD_STATE_SIZE},), got {vector.shape}')
    return WorldState(*np.split(vector, _SPLITS))


def world_state_from_observation(observation) -> WorldState:
    """Rebuilds the snapshot from a grasp_and_stack observation's `world_state` entry."""
    if WORLD_STATE_KEY not in observation:
        raise KeyError(f'observation lacks {WORLD_STATE_KEY!r} (it has {sorted(observation)}); only the '
                       f'grasp_and_stack task exposes the whole world state')
    return unflatten_world_state(observation[WORLD_STATE_KEY])


class World:
    """The arena with the JACO arm and hand, the prism and the cube, attached once and never recompiled."""

    def __init__(self):
        self.arena = arena_module.TableTop()
        self.arm = kinova.JacoArm()
        # The arm's joint torque sensors need MuJoCo's acceleration-stage pass at every physics step,
        # about 6% of a step, and no state vector reads torques; without them the physics is the same.
        # The arm's `joints_torque` observable read them: enabled, it now says so.
        for sensor in self.arm.joint_torque_sensors:
            sensor.remove()
        self.arm.observables.add_observable('joints_torque', observable.Generic(_no_torque_sensors),
                                            enabled=False)
        self.hand = kinova.JacoHand(use_pinch_site_as_tcp=True)
        self.arm.attach(self.hand)
        self.arena.attach(self.arm).pos = constants.ARM_BASE_POSITION
        self.prism = props.Prism()
        self.cube = props.Cube()
        self.prism_joint = self.arena.add_free_entity(self.prism).freejoint
        self.cube_joint = self.arena.add_free_entity(self.cube).freejoint
        self.joints = list(self.arm.joints) + list(self.hand.joints)
        self.actuators = list(self.arm.actuators) + list(self.hand.actuators)
        self._indices = None

    @property
    def joint_names(self):
        """Full MJCF identifiers of the six arm joints, as dm_control's inverse kinematics wants them."""
        return [joint.full_identifier for joint in self.arm.joints]

    def bind(self, physics):
        """Caches the model indices a snapshot reads, so that `snapshot` costs microseconds."""
        model = physics.model.ptr
        geom_id = lambda element: physics.bind(element).element_id
        # Each geom's kind, so that one table lookup classifies every contact of a step.
        geom_kind = np.zeros(physics.model.ngeom, dtype=np.int64)
        geom_kind[geom_id(self.arena.table)] = _TABLE
        geom_kind[geom_id(self.prism.geom)] = _PRISM
        geom_kind[geom_id(self.cube.geom)] = _CUBE
        for geom in self.hand.mjcf_model.find_all('geom'):
            geom_kind[geom_id(geom)] = _HAND
        for finger, kind in ((1, _THUMB), (3, _FINGER_3)):
            for body in (f'b_finger_{finger}', f'b_finger_tip_{finger}'):
                for geom in self.hand.mjcf_model.find('body', body).geom:
                    geom_kind[geom_id(geom)] = kind
        self._indices = dict(
            qpos=np.array([model.jnt_qposadr[physics.bind(j).element_id] for j in self.joints]),
            qvel=np.array([model.jnt_dofadr[physics.bind(j).element_id] for j in self.joints]),
            ctrl=np.array([physics.bind(a).element_id for a in self.actuators]),
            pinch=physics.bind(self.hand.pinch_site).element_id,
            # Bodies read for positions: the three fingertips, the prism, the cube.
            bodies=np.array([physics.bind(self.hand.mjcf_model.find('body', f'b_finger_tip_{i}')).element_id
                             for i in (1, 2, 3)] + [physics.bind(self.prism.body).element_id,
                                                    physics.bind(self.cube.body).element_id]),
            # Sites read for positions: the pinch site, the prism's bottom, the cube's top.
            sites=np.array([physics.bind(self.hand.pinch_site).element_id,
                            physics.bind(self.prism.bottom_site).element_id,
                            physics.bind(self.cube.top_site).element_id]),
            geom_kind=geom_kind,
            prism_qpos=model.jnt_qposadr[physics.bind(self.prism_joint).element_id],
            cube_qpos=model.jnt_qposadr[physics.bind(self.cube_joint).element_id],
            prism_qvel=model.jnt_dofadr[physics.bind(self.prism_joint).element_id],
            cube_qvel=model.jnt_dofadr[physics.bind(self.cube_joint).element_id],
        )
        for name in ('qpos', 'qvel', 'ctrl'):
            self._indices[name + '_slice'] = _as_slice(self._indices[name])
        return self._indices

    @property
    def indices(self):
        if self._indices is None:
            raise RuntimeError('World.bind(physics) must be called before reading indices')
        return self._indices

    def snapshot(self, physics) -> WorldState:
        """Reads the world state from `physics` (positions must be up to date, as after a step)."""
        idx = self.indices
        data = physics.data.ptr
        contacts = np.zeros(len(_CONTACT_PAIRS))
        if data.ncon:
            kinds = idx['geom_kind'][data.contact.geom]  # (ncon, 2)
            present = set((kinds[:, 0] * _NUM_KINDS + kinds[:, 1]).tolist())
            for i, codes in enumerate(_PAIR_CODE_LIST):
                if not present.isdisjoint(codes):
                    contacts[i] = 1.0
        # One gather per MuJoCo array; the fields are rows of these fresh copies.
        bodies = idx['bodies']
        body_pos = data.xpos[bodies]
        prop_quat = data.xquat[bodies[3:]]
        prop_xmat = data.xmat[bodies[3:]]
        site_pos = data.site_xpos[idx['sites']]
        return WorldState(
            joint_pos=data.qpos[idx['qpos_slice']].copy(),
            joint_vel=data.qvel[idx['qvel_slice']].copy(),
            pinch_pos=site_pos[0],
            pinch_xmat=data.site_xmat[idx['pinch']].copy(),
            thumb_tip_pos=body_pos[0],
            finger_2_tip_pos=body_pos[1],
            finger_3_tip_pos=body_pos[2],
            prism_pos=body_pos[3],
            prism_quat=prop_quat[0],
            prism_xmat=prop_xmat[0],
            prism_bottom_pos=site_pos[1],
            cube_pos=body_pos[4],
            cube_quat=prop_quat[1],
            cube_xmat=prop_xmat[1],
            cube_top_pos=site_pos[2],
            contacts=contacts)


def _no_torque_sensors(physics):
    del physics  # Unused.
    raise ValueError("the JACO arm's joints_torque observable has no sensors to read: this world removes the "
                     "arm's joint torque sensors, which no concept reads and which cost about 6% of every "
                     "physics step (tasks/shared/world.py)")


def _as_slice(indices: np.ndarray):
    """A slice equal to `indices` where they are contiguous (a view, not a gather), else the array."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices
