"""Lift: close the opposed fingers on the prism and lift it straight up.

Starts in Orient's success set: the open hand aligned with the prism, the pinch point 1.5 cm above its
centre. Reward, Appendix A; terminals, Appendix B; state, Table 1; action, Table 2 (joints 1-3 and the
opposed fingers 1 and 3; finger 2 gets no command, joints 4-6 hold still).
"""

import collections
import dataclasses
from typing import Optional, Tuple, Union

from dm_control import composer
import numpy as np

from tasks import orient
from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers
from tasks.shared import recorded_starts
from tasks.shared import world as world_module

THUMB, FINGER_2, FINGER_3 = 6, 7, 8  # Indices of the fingers among the nine joints.
_START_TRIES = 20
# Lift starts in the default Orient's success set, so the fingers close across the axes it aligns to.
_GRASP_AXES = geometry.axis_indices(orient.OrientConfig().grasp_axes)


@dataclasses.dataclass(frozen=True)
class LiftConfig:
    """Every constant of the Lift concept. Paper values where it gives them; our choices say so."""
    step_limit: int = constants.SUBTASK_STEP_LIMIT  # Paper.
    alpha_p: float = 1.0  # Paper gives none; linear (0.4, Orient's sharpness, pays little until closed).
    alpha_h: float = 4.0  # Paper.
    w_p: float = 0.2  # Choice: best shaped reward w_p + w_h = 1; holding a pinch earns little more
    w_h: float = 0.8  # than closing, so that lifting pays (at 0.5 and 0.5 TRPO learned to hold).
    bonus: float = 50.0  # Choice: exceeds (step_limit + 1) / 2 = 25.5.
    p_max: float = 0.105  # Fingertip distance of the fully open hand, in metres (measured in the model).
    # eps_p: fingertip distance below which the fingers count as pinched; measured 0.044 on the 3 cm
    # prism. The appendix's "p > eps_p" case is this pinched case: p can only fall below eps_p by closing.
    pinch_threshold: float = 0.05
    # Choice: the pinched case also needs both opposed fingers (thumb and finger 3) to touch the prism.
    # The paper's literal p < eps_p (False) pays for closing on nothing: with it TRPO learned to close
    # the fingers beside the prism, and with any hand contact, on top of it.
    pinch_needs_prism_contact: bool = True
    # Choice: r_p measures closure towards the prism's width w, 1 - (|p - w| / (p_max - w)) ** alpha_p,
    # so that closing past it on nothing earns less. w = 0 is the paper's 1 - (p / p_max) ** alpha_p,
    # which pays most for fingers closed on air (TRPO found that too).
    pinch_grip_width: float = 0.044  # Fingertip distance with the 3 cm prism between them (measured).
    # Choice: r_p is scaled by r_c = 1 - min(c / centring_range, 1), c the pinch point's offset from the
    # prism's centre along the finger line, so that closing pays only with the prism between the
    # fingers (TRPO otherwise learned to close beside it). 0 is the paper's r_p.
    centring_range: float = 0.03
    # Choice, off (0) by default: the whole reward, the success bonus too, is scaled by
    # r_l = 1 - min(l / long_axis_range, 1), l the pinch point's offset from the prism's centre along the
    # prism's long axis, so that a grasp at the centre pays most: one off it turns the prism in the grip on
    # Staging-2's carry (docs/experiments.md, "Version 0.25"). 0 is the paper's reward.
    long_axis_range: float = 0.0
    # Choice, off (0) by default: the whole reward is also scaled by r_g = 1 - min(max(g, 0) /
    # grasp_depth_range, 1), g the grasp depth (`grasp_depth`: how far the prism's centre sits beyond the
    # pinch point along the hand's axis), so that a grasp deep in the hand pays most: Staging-2's carry
    # drops a prism held 1.6 cm or more out (docs/experiments.md, "Version 0.25"). 0 is the paper's reward.
    grasp_depth_range: float = 0.0
    # Choice: that share of the unpinched reward pays for each opposed finger touching the prism. Off: at
    # 0.5 TRPO learned to push the prism with one finger.
    touch_weight: float = 0.0
    # Choice, a guiding terminal: fingertips closer than this without pinching the prism closed on air
    # (fully closed they are 3.0 cm apart; on the prism 3.4-4.4 cm). 0 keeps the paper's terminals.
    missed_grasp_pinch: float = 0.032
    # Choice, a guiding terminal, off (None) by default: the episode ends when the pinch point is more
    # than this many metres below the prism's centre, the hand pushed down past a prism it has not
    # pinched (greedy policies at 1 M samples timed out so, fingers open, 2-3.4 cm below it).
    hand_below_prism: Optional[float] = None
    # Choice, a guiding terminal, off (None) by default: the episode ends when the prism tips more than
    # this many degrees (`prism_tipped`). The paper ends Orient so at 15; in a network the Grasp
    # selector's region does, so a Lift that tips the prism on the way up fails there, where its own
    # task, without this, lets it go on.
    tip_limit: Optional[float] = None
    lift_height: float = 0.05  # eps_h = h_max: height of the prism's centre above its rest, in metres.
    # Choice, off (None) by default: success also needs the prism's centre at most this many metres
    # beyond the pinch point along the hand's axis (pinch frame z), a grasp deep enough in the hand for
    # Staging-2's carry, and r_h pays only in such a grasp; the prisms Staging-2 drops sit 0.7-2 cm
    # out, against 0.3 cm for the median carried one (docs/experiments.md, "Version 0.9").
    grasp_depth_max: Optional[float] = None
    cylinder_radius: float = 0.04  # Paper: a tight virtual cylinder about the start; radius a choice.
    hand_distance_max: float = 0.1  # Pinch point to prism centre beyond which the episode ends. Choice.
    # Start: anywhere in Orient's success set, moving, as a learned Orient leaves it (measured: pinch
    # point up to 1 cm from the goal, finger line up to 10 degrees off, hand tilted up to 10 degrees,
    # arm joint speeds of 0.4-1.6 rad/s).
    start_radius: float = 0.01  # Pinch point within this ball about Orient's goal (Orient's eps_d), m.
    start_yaw_range: float = np.radians(10.0)  # +- rad about the aligned yaw (Orient's eps_theta).
    start_tilt: float = np.radians(10.0)  # Largest tilt of the hand from pointing down, rad.
    start_joint_speed: float = 0.3  # Std of the arm joints' start velocities, rad/s.
    # Choice, a training aid, off (0) by default: this share of the starts draws its yaw offset from the
    # outer start_yaw_edge_fraction of +-start_yaw_range. Evaluations keep the uniform draw; with 0 no
    # extra draw is made, so a seed gives the same starts as without the option (what it did:
    # docs/experiments.md, "What Lift needed").
    start_yaw_edge_share: float = 0.0
    start_yaw_edge_fraction: float = 0.3
    # Choice, off by default (Table 1 gives Lift no prism orientation, so a start 10 degrees off looks
    # like an aligned one until the fingers push the prism): also observe the finger line's signed yaw
    # and pitch against the prism's grasp axis (its y), in degrees / 90, as Orient's option of this name
    # does. The shipped Lift observes it (docs/experiments.md, "What Lift needed").
    signed_finger_line: bool = False
    # Choice, off (None) by default, as Stack's option of this name: an npz of physics states recorded
    # at the network's Lift activations (`python -m launch.handoffs --concept lift --save-starts FILE`),
    # or a tuple of them, from which recorded_start_share of the resets start instead of the parametric
    # starts above.
    recorded_starts: Optional[Union[str, Tuple[str, ...]]] = None
    recorded_start_share: float = 0.5

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, alpha_p=configs.POSITIVE, alpha_h=configs.POSITIVE, w_p=configs.NON_NEGATIVE,
        w_h=configs.NON_NEGATIVE, bonus=configs.POSITIVE, p_max=configs.POSITIVE,
        pinch_threshold=configs.POSITIVE, pinch_grip_width=configs.NON_NEGATIVE,
        centring_range=configs.NON_NEGATIVE, long_axis_range=configs.NON_NEGATIVE,
        grasp_depth_range=configs.NON_NEGATIVE, touch_weight=configs.UNIT_INTERVAL,
        missed_grasp_pinch=configs.NON_NEGATIVE, hand_below_prism=configs.POSITIVE, tip_limit=configs.DEGREES,
        lift_height=configs.POSITIVE, grasp_depth_max=configs.POSITIVE, cylinder_radius=configs.POSITIVE,
        hand_distance_max=configs.POSITIVE,
        start_radius=configs.NON_NEGATIVE, start_yaw_range=configs.between(0.0, np.pi),
        start_tilt=configs.between(0.0, np.pi / 2), start_joint_speed=configs.NON_NEGATIVE,
        start_yaw_edge_share=configs.UNIT_INTERVAL, start_yaw_edge_fraction=configs.UNIT_INTERVAL,
        recorded_start_share=configs.UNIT_INTERVAL)

    def __post_init__(self):
        configs.check_fields(self)
        if not self.pinch_grip_width < self.p_max:
            raise ValueError(f'`pinch_grip_width` = {self.pinch_grip_width} must be below `p_max` = '
                             f'{self.p_max}, the open hand\'s fingertip distance')
        concept.check_bonus('bonus', self.bonus, self.w_p + self.w_h, self.step_limit)


def _falloff(distance: float, scale: float) -> float:
    """1 at distance 0, falling linearly to 0 at `scale` and beyond: the reward's centring factors."""
    return 1.0 - min(distance / scale, 1.0)


class LiftConcept(concept.ConceptDefinition):
    """Lift's definition, shared by its task and by concept networks."""

    name = 'lift'
    controlled_joints = (0, 1, 2, THUMB, FINGER_3)

    def __init__(self, config: LiftConfig = LiftConfig()):
        super().__init__(config)

    def hard_coded_velocities(self):
        return np.zeros(constants.NUM_JOINTS)  # Joints 4-6 hold still; finger 2 gets no command.

    def begin(self, world):
        return {'prism_start_xy': world.prism_pos[:2].copy()}

    def feature_sizes(self):
        sizes = collections.OrderedDict(joint_sin_cos=18, joint_vel=9, pinch_to_prism_distance=1,
                                        pinch_to_prism=3, prism_xy_from_start=2)
        if self.config.signed_finger_line:
            sizes['finger_line_yaw_pitch'] = 2
        return sizes

    def features(self, world, context):
        to_prism = world.prism_pos - world.pinch_pos
        features = collections.OrderedDict(
            joint_sin_cos=concept.joint_sin_cos(world.joint_pos),
            joint_vel=world.joint_vel.copy(),
            pinch_to_prism_distance=np.array([np.sqrt(to_prism @ to_prism)]),
            pinch_to_prism=to_prism,
            prism_xy_from_start=world.prism_pos[:2] - context['prism_start_xy'])
        if self.config.signed_finger_line:
            features['finger_line_yaw_pitch'] = concept.finger_line_yaw_pitch(world, _GRASP_AXES)
        return features

    def height(self, world) -> float:
        """Height of the prism's centre above where it rests on the table."""
        return world.prism_pos[2] - constants.PRISM_HALF_SIZE[2]

    def pinch(self, world) -> float:
        """Distance between the two opposed fingertips."""
        return geometry.distance(world.thumb_tip_pos, world.finger_3_tip_pos)

    def closed_on_air(self, world, gap: float) -> bool:
        """Whether the opposed fingertips are closer than `gap` without pinching the prism: a missed grasp."""
        p = self.pinch(world)
        return p < gap and not self.pinched(world, p)

    def fingertip_gap(self, world, gap: float) -> concept.Measurement:
        """The opposed fingertips' distance against `gap`, for a missed grasp."""
        return concept.Measurement('fingertip gap', self.pinch(world), '<', gap, 'm')

    def pinched(self, world, p: float) -> bool:
        """Whether fingertips `p` apart count as pinching the prism."""
        if self.config.pinch_needs_prism_contact and not (
                world.contacts[world_module.CONTACT_PRISM_THUMB]
                and world.contacts[world_module.CONTACT_PRISM_FINGER_3]):
            return False
        return p < self.config.pinch_threshold

    def centring(self, world) -> float:
        """r_c: 1 with the prism's centre midway between the fingers, falling to 0 at centring_range."""
        if not self.config.centring_range:
            return 1.0
        offset = abs((world.pinch_pos - world.prism_pos) @ geometry.finger_line(world.pinch_xmat))
        return _falloff(offset, self.config.centring_range)

    def long_axis_offset(self, world) -> float:
        """The pinch point's offset from the prism's centre along the prism's long axis (its x), in metres."""
        return float((world.pinch_pos - world.prism_pos) @ world.prism_xmat.reshape(3, 3)[:, 0])

    def grasp_depth(self, world) -> float:
        """How far the prism's centre sits beyond the pinch point along the hand's axis (pinch frame z,
        out of the palm), in metres: small for a grasp deep in the hand."""
        return float((world.prism_pos - world.pinch_pos) @ world.pinch_xmat.reshape(3, 3)[:, 2])

    def succeeded(self, world, context):
        del context  # Unused.
        depth_max = self.config.grasp_depth_max
        return self.height(world) > self.config.lift_height and (depth_max is None
                                                                 or self.grasp_depth(world) <= depth_max)

    def failure(self, world, context):
        tip_limit = self.config.tip_limit
        if tip_limit is not None and geometry.tilt_degrees(world.prism_xmat) > tip_limit:
            return concept.Outcome.PRISM_TIPPED
        drift = world.prism_pos[:2] - context['prism_start_xy']
        if np.sqrt(drift @ drift) > self.config.cylinder_radius:
            return concept.Outcome.PRISM_LEFT_CYLINDER
        if geometry.distance(world.pinch_pos, world.prism_pos) > self.config.hand_distance_max:
            return concept.Outcome.HAND_TOO_FAR
        p = self.pinch(world)
        below = self.config.hand_below_prism
        if below is not None and world.pinch_pos[2] < world.prism_pos[2] - below and not self.pinched(world, p):
            return concept.Outcome.HAND_TOO_LOW
        if self.closed_on_air(world, self.config.missed_grasp_pinch):
            return concept.Outcome.GRASP_MISSED
        return None

    def measure(self, outcome, world, context):
        c, o = self.config, concept.Outcome
        if outcome is o.PRISM_TIPPED and c.tip_limit is not None:
            return (concept.tilt(world, c.tip_limit),)
        if outcome is o.PRISM_LEFT_CYLINDER:
            drift = world.prism_pos[:2] - context['prism_start_xy']
            return (concept.Measurement('prism drift', float(np.sqrt(drift @ drift)), '>', c.cylinder_radius,
                                        'm'),)
        if outcome is o.HAND_TOO_FAR:
            return (concept.hand_distance(world, c.hand_distance_max),)
        if outcome is o.HAND_TOO_LOW and c.hand_below_prism is not None:
            return (concept.Measurement('hand below the prism', float(world.prism_pos[2] - world.pinch_pos[2]),
                                        '>', c.hand_below_prism, 'm'),)
        if outcome is o.GRASP_MISSED:
            return (self.fingertip_gap(world, c.missed_grasp_pinch),)
        return ()

    def reward(self, world, context, t):
        reward = self._shaped_reward(world, context, t)
        if self.config.long_axis_range:  # r_l.
            reward *= _falloff(abs(self.long_axis_offset(world)), self.config.long_axis_range)
        if self.config.grasp_depth_range:  # r_g.
            reward *= _falloff(max(self.grasp_depth(world), 0.0), self.config.grasp_depth_range)
        return reward

    def _shaped_reward(self, world, context, t):
        c = self.config
        decay = concept.step_decay(t, c.step_limit)
        if self.succeeded(world, context):
            return decay * c.bonus
        p = self.pinch(world)
        if self.pinched(world, p):
            h = self.height(world)
            r_h = (min(max(h, 0.0), c.lift_height) / c.lift_height) ** c.alpha_h
            if c.grasp_depth_max is not None and self.grasp_depth(world) > c.grasp_depth_max:
                r_h = 0.0  # Height pays only in a grasp that can succeed: a shallow one must be redone.
            return decay * (c.w_p + c.w_h * r_h)
        span = c.p_max - c.pinch_grip_width
        r_p = 1.0 - (min(abs(p - c.pinch_grip_width), span) / span) ** c.alpha_p
        touching = 0.5 * (world.contacts[world_module.CONTACT_PRISM_THUMB]
                          + world.contacts[world_module.CONTACT_PRISM_FINGER_3])
        return decay * c.w_p * ((1 - c.touch_weight) * r_p * self.centring(world) + c.touch_weight * touching)

    def reward_bounds(self):
        return 0.0, self.config.bonus


def _yaw_offset(config: LiftConfig, random_state) -> float:
    """The hand's yaw off the prism's: uniform in +-start_yaw_range, or in its outer edges for
    start_yaw_edge_share of the starts."""
    if config.start_yaw_edge_share and random_state.uniform() < config.start_yaw_edge_share:
        magnitude = random_state.uniform(1.0 - config.start_yaw_edge_fraction, 1.0)
        return random_state.choice((-1.0, 1.0)) * magnitude * config.start_yaw_range
    return random_state.uniform(-1, 1) * config.start_yaw_range


def start_state(config: LiftConfig):
    """Orient's success set: the open hand aligned with the prism, pinch point near Orient's goal."""
    definition = LiftConcept(config)
    orient_definition = orient.OrientConcept()
    pre_grasp_height = orient_definition.config.pre_grasp_height

    def initialize(physics, world, poser, random_state):
        prism, cube = initializers.sample_prop_poses(random_state)
        initializers.place_props_on_table(physics, world, prism, cube)
        goal = np.array([prism[0], prism[1], constants.PRISM_HALF_SIZE[2] + pre_grasp_height])
        for _ in range(_START_TRIES):  # Yaw and tilt add up: redraw the hand until Orient would succeed.
            yaw = prism[2] + _yaw_offset(config, random_state)
            pinch_quat = initializers.tilted(initializers.pinch_down_quat(yaw), random_state,
                                             config.start_tilt)
            initializers.place_hand(physics, world, poser, random_state,
                                    goal + initializers.uniform_in_ball(random_state, config.start_radius),
                                    yaw, constants.FINGERS_OPEN_QPOS, definition.hard_coded_velocities(),
                                    pinch_quat=pinch_quat, joint_speed=config.start_joint_speed)
            if orient_definition.succeeded(world.snapshot(physics), {}):
                return
            initializers.place_props_on_table(physics, world, prism, cube)  # Undo any nudge.
        raise composer.EpisodeInitializationError(
            f'no start in Orient\'s success set after {_START_TRIES} draws')

    return recorded_starts.or_parametric(initialize, config.recorded_starts, config.recorded_start_share)
