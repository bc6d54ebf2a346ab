"""Finger 2 tucked in while the open hand comes down over a prism that stands near the cube.

No concept commands the JACO's finger 2 from Staging-1 to Lift. Held fully open it reaches some 7 cm from
the pinch point on the side of the hand that faces the cube (the hand comes down at yaw 0, the cube stands
towards -x of the prism), and where the cube stands near the prism its tip comes down on the cube's top
and holds the hand above the prism: Orient runs out of steps short of its goal, Lift closes the fingers
above the prism. Tucked half way in, finger 2 clears the cube.

The learned Orient and Lift read all nine joint angles but were trained with finger 2 open; they are shown
it open (at rest at its open angle), since its angle is no part of what they do.
"""

import dataclasses

import numpy as np

from cnrl_suite import concepts
from tasks import lift
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry

FINGER_2 = lift.FINGER_2  # Finger 2's index among the nine joints.


@dataclasses.dataclass(frozen=True)
class TuckConfig:
    """How far finger 2 tucks in, and where."""

    # Finger 2's joint angle while tucked, rad (0.15 open, 1.35 closed). Choice: the middle of the angles
    # that measured alike, 0.6-1.0.
    angle: float = 0.8
    # Distance of the prism's centre from the cube's, on the table, within which finger 2 tucks, metres
    # (the props stand at least 12 cm apart). Choice.
    cube_distance: float = 0.16
    gain: float = 10.0  # Finger 2's velocity command per radian short of `angle`, 1/s. Choice.

    FIELD_BOUNDS = dict(angle=configs.between(*constants.FINGER_RANGE), cube_distance=configs.POSITIVE,
                        gain=configs.POSITIVE)

    def __post_init__(self):
        configs.check_fields(self)


def cube_near(world, config: TuckConfig = TuckConfig()) -> bool:
    """Whether the cube stands within `config.cube_distance` of the prism, on the table."""
    return geometry.distance(world.prism_pos[:2], world.cube_pos[:2]) < config.cube_distance


def finger_2_seen_open(world):
    """`world` with finger 2 at rest at its open angle: what the learned concepts saw in training."""
    joint_pos, joint_vel = world.joint_pos.copy(), world.joint_vel.copy()
    joint_pos[FINGER_2] = constants.FINGERS_OPEN_QPOS[FINGER_2 - constants.NUM_ARM_JOINTS]
    joint_vel[FINGER_2] = 0.0
    return world._replace(joint_pos=joint_pos, joint_vel=joint_vel)


class FingerTuckingConcept(concepts.ControlConcept):
    """A control concept that leaves finger 2 alone, made to tuck it where the cube is near; a learned one
    sees finger 2 open."""

    def __init__(self, node: concepts.ControlConcept, config: TuckConfig = TuckConfig()):
        if FINGER_2 in node.definition.controlled_joints:
            raise ValueError(f'{node.name} commands finger 2 itself; it cannot be tucked')
        super().__init__(**concepts.looking_like(node))
        self.config = config

    def act(self, world, context) -> np.ndarray:
        seen = finger_2_seen_open(world) if self.kind == 'learned' else world
        velocities = np.array(super().act(seen, context), dtype=np.float64)
        if cube_near(world, self.config):
            error = self.config.angle - world.joint_pos[FINGER_2]
            velocities[FINGER_2] = np.clip(self.config.gain * error, -constants.FINGER_VELOCITY_LIMIT,
                                           constants.FINGER_VELOCITY_LIMIT)
        return velocities
