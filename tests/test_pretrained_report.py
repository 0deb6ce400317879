"""The shipped policies' report evaluates each with its task's baselines, tracking ones on two profiles."""

from ultra_spine_agents.evaluation.pretrained import TRACKING_PROFILES, merge_tables, report_job, report_jobs


def test_tracking_policies_are_also_evaluated_on_the_bend_and_return_profile():
    assert report_jobs("track") == [None, *TRACKING_PROFILES] and "bend_and_return" in TRACKING_PROFILES
    assert report_jobs("bend") == [None]
    job = report_job("track", "bend_and_return")
    assert job.env_id == "UltraSpine/Track-v3" and job.stem == "pretrained_track_bend_and_return"
    assert job.env_kwargs["track"]["profile"] == "bend_and_return" and "reward" not in job.env_kwargs
    assert job.title == "track: UltraSpine/Track-v3, bend_and_return references"
    job = report_job("bend")
    assert job.stem == "pretrained_bend" and "track" not in job.env_kwargs
    assert job.env_kwargs["randomization"]["gear_ratio_error"] == 0.15
    assert job.baselines == ("ik_open_loop", "ik_feedback", "ik_adaptive") and job.title == "bend: UltraSpine/Bend-v3"


def test_reports_record_a_shipped_policy_relative_to_the_package(tmp_path):
    from ultra_spine_agents.runs import portable_policy_path, resolve_policy

    assert portable_policy_path(resolve_policy("bend")) == "ultra_spine_agents/pretrained/bend/model.zip"
    own = tmp_path / "run" / "model.zip"
    assert portable_policy_path(own) == str(own)  # anything else as given


def test_only_some_policies_replaces_their_tables_and_keeps_the_others():
    existing = "### bend: B\n\nold bend\n\n### track: T\n\ntrack table\n"
    merged = merge_tables(existing, {"bend: B": "### bend: B\n\nnew bend\n", "new: N": "### new: N\n\nn\n"})
    assert merged == "### bend: B\n\nnew bend\n\n### track: T\n\ntrack table\n\n### new: N\n\nn\n"
    assert merge_tables("", {"a: A": "### a: A\n\nx\n"}) == "### a: A\n\nx\n"  # a full run: its own tables
    assert merge_tables(merged, {}) == merged  # read back unchanged
    inline = "### a: A\n\nx ### not a heading\n"
    assert merge_tables(inline, {}) == inline  # only a line's start opens a section
