"""Named queries: each becomes a view of the catalog, so `atcrf sql "select * from NAME"`."""

from __future__ import annotations

from schemas.vocab import UNKNOWN_SUBJECT

# rows of the leave-one-subject-out folds: robot logs (source rosbag) and sessions of unknown
# subject (mcap: sources) are labelled in folds of their own (fold-robot, fold-unknown) by a model
# of every training subject, so they are not folds of the cross-validation
IN_CROSS_VALIDATION = (
    f"subject <> '{UNKNOWN_SUBJECT}' and subject not in (select subject from sessions where source = 'rosbag')"
)

NAMED_QUERIES: dict[str, str] = {
    # metrics of the results tree, stamped with the run that last refreshed it (the latest run)
    "metrics": "select (select max(run_id) from runs) as run_id, * from fold_metrics",
    # over the leave-one-subject-out folds (IN_CROSS_VALIDATION); every fold's rows: see `metrics`
    "metrics_summary": (
        "select run_id, method, task, target, segmentation, horizon_s, metric, avg(value) as mean, "
        "stddev_samp(value) / sqrt(count(*)) as stderr, count(*) as folds, sum(n) as n "
        f"from metrics where {IN_CROSS_VALIDATION} "
        "group by all order by task, target, segmentation, method, metric, horizon_s"
    ),
    # anticipation top-3 per subject (= per fold), e.g. at 3 s for one method:
    # select subject, top3 from anticipation_top3 where method = 'markov' and horizon_s = 3
    #   and target = 'sub_activity' and segmentation = 'ground_truth'
    "anticipation_top3": (
        "select run_id, method, segmentation, target, horizon_s, subject, fold, "
        "max(value) filter (where metric = 'top3') as top3, "
        "max(value) filter (where metric = 'top3_non_null') as top3_non_null, "
        "max(n) filter (where metric = 'top3') as frames from metrics where task = 'anticipation' "
        "group by all order by method, segmentation, target, horizon_s, subject"
    ),
    # the robot's response (paper section 8.4) per instruction kind and policy, e.g. success rate per
    # scenario kind: select kind, policy, success_rate, decisions from response_success
    "response_success": (
        "select run_id, target as kind, method as policy, "
        "max(value) filter (where metric = 'success_rate') as success_rate, "
        "max(value) filter (where metric = 'false_negative_rate') as false_negative_rate, "
        "max(value) filter (where metric = 'false_positive_rate') as false_positive_rate, "
        "max(value) filter (where metric = 'opened_in_time_rate') as opened_in_time_rate, "
        "max(value) filter (where metric = 'median_lead_time_s') as median_lead_time_s, "
        "max(n) filter (where metric = 'success_rate') as decisions from metrics where task = 'response' "
        "group by all order by kind, policy"
    ),
    # the SSVM's C and loss the fit step chose per fold, with the inner cross-validation's criterion there
    "chosen_hyperparameters": (
        "select h.fold, h.C, h.loss, avg(s.criterion) as inner_criterion, count(s.criterion) as inner_folds "
        "from hyperparameters h left join hyperparameters s on s.fold = h.fold and s.C = h.C and s.loss = h.loss "
        "and s.held_out_subject is not null where h.held_out_subject is null group by all order by h.fold"
    ),
    # the failures of the latest run (a failure is never cached, so each run tries it again);
    # `steps` keeps every run's
    "failed_steps": (
        "select run_id, step, target, error from steps where status = 'failed' "
        "and run_id = (select max(run_id) from runs) order by step, target"
    ),
    "latest_steps": (
        "select * from steps qualify row_number() over (partition by step, target order by run_id desc, "
        "finished_at desc) = 1"
    ),
    "sessions_per_subject": (
        "select subject, count(*) as sessions, sum(n_frames) as frames from sessions group by 1 order by 1"
    ),
    "sessions_per_activity": (
        "select activity, count(*) as sessions, avg(duration_s) as mean_duration_s from sessions group by 1 order by 1"
    ),
    "step_times": (
        "select step, count(*) filter (where status = 'ran') as ran, "
        "count(*) filter (where status = 'cached') as cached, count(*) filter (where status = 'failed') as failed, "
        "sum(seconds) as seconds from steps group by 1 order by 1"
    ),
}
