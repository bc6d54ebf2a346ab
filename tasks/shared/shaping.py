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


def grasp_axes(config):
    """The config's allowed axes as indices, and the matching theta_xy_max."""
    axes = geometry.axis_indices(config.grasp_axes)
    return axes, theta_xy_max(axes)
