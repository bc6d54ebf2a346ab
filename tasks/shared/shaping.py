"""Appendix A's shaping terms that Orient and Stack share: align the finger line, reach the goal."""

from tasks.shared import geometry


def theta_xy_max(axes) -> float:
    """The largest theta_xy can be: 45 degrees with two allowed axes (the paper's), 90 with one."""
    return 45.0 if len(axes) > 1 else 90.0


def align_and_reach(config, d: float, theta_xy: float, theta_z: float, theta_xy_limit: float) -> float:
    """w_theta r_theta + w_d r_d, before the time decay.

    r_theta = 1 - (0.5 (theta_xy / theta_xy_max + theta_z / 90)) ** alpha_theta and
    r_d = 1 - (d / d_max) ** alpha_d, with d capped at d_max (beyond it the episode has ended).
    """
    r_theta = 1.0 - (0.5 * (theta_xy / theta_xy_limit + theta_z / 90.0)) ** config.alpha_theta
    r_d = 1.0 - (min(d, config.d_max) / config.d_max) ** config.alpha_d
    return config.w_theta * r_theta + config.w_d * r_d


def lowest_align_and_reach(config, theta_xy_limit: float) -> float:
    """The least `align_and_reach` pays: negative where theta_xy can exceed theta_xy_limit.

    theta_xy is the finger line's angle to the nearest allowed axis in three dimensions, so with two
    axes it passes 45 degrees when the line tilts out of the xy plane (a prism turned on end in the
    grip: 86 degrees with theta_z at 85), and r_theta falls below 0, to 1 - 1.5 ** alpha_theta at
    theta_xy = theta_z = 90. r_d is never below 0.
    """
    lowest_r_theta = 1.0 - (0.5 * (90.0 / theta_xy_limit + 1.0)) ** config.alpha_theta
    return config.w_theta * min(lowest_r_theta, 0.0)


def grasp_axes(config):
    """The config's allowed axes as indices, and the matching theta_xy_max."""
    axes = geometry.axis_indices(config.grasp_axes)
    return axes, theta_xy_max(axes)
