"""Tests for the training-evaluation summary that launch.plot_concepts prints per run (`seed_summaries`)."""

from cnrl_suite import seed_summaries


def _evaluations(*rates):
    return [dict(updates=i + 1, env_steps=100 * (i + 1), success_rate=rate)
            for i, rate in enumerate(rates)]


def test_summary_first_95_best_and_late_mean():
    evaluations = _evaluations(0.5, 0.95, 0.9, 1.0, 0.8, 1.0)
    summary = seed_summaries.evaluation_summary(evaluations, mean_from=300, mean_to=500)
    assert summary['first_95_env_steps'] == 200
    assert summary['best_success_rate'] == 1.0 and summary['best_env_steps'] == 400  # The first best.
    assert summary['late_evaluations'] == 3  # At 300, 400 and 500: both ends count.
    assert abs(summary['late_mean_success_rate'] - 0.9) < 1e-12
    assert seed_summaries.evaluation_summary(evaluations, mean_from=300)['late_evaluations'] == 4


def test_summary_of_a_run_that_never_reached_95():
    summary = seed_summaries.evaluation_summary(_evaluations(0.1, 0.9), mean_from=1000)
    assert summary['first_95_env_steps'] is None and summary['late_mean_success_rate'] is None
    assert seed_summaries.describe_evaluations(summary) == 'never 95%, best 0.90 at 200'  # pylint: disable=protected-access
