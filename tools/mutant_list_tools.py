"""Mutants of the outputs, signals, figures, compare and cluster code (see tools/mutants.py)."""

MUTANTS = [
    # -- never lose (issue 11) ---------------------------------------------------------------
    {
        "id": "stop-flag",
        "what": "the compiled loop never looks at the stop flag",
        "file": "src/teleobs/simulation/compiled.py",
        "old": "        if k % STOP_EVERY == 0 and ctrl[0] != 0:\n",
        "new": "        if k % STOP_EVERY == 0 and ctrl[0] != 0 and k < 0:\n",
        "tests": ("tests/test_signals.py::test_an_interruption_stops_the_compiled_loop_thread",),
        "origin": "never lose (issue 11)",
    },
    # the overflow of math.floor (int64 in numba) is undefined behaviour of the compiled code:
    # the test compares both engines at a resolution of 1e-20 rad, as it was written to
    {
        "id": "floor",
        "what": "the compiled quantiser back on math.floor",
        "file": "src/teleobs/plant/sensors.py",
        "old": "            yi = resolution * np.floor(yi / resolution + 0.5)",
        "new": "            yi = resolution * math.floor(yi / resolution + 0.5)",
        "tests": ("tests/test_signals.py::"
                  "test_the_quantiser_of_both_engines_agrees_on_a_tiny_step",),
        "origin": "never lose (issue 11)",
    },
    # tests chosen that are refused again later by --force's marker check, so that the mutant
    # writes nothing outside tmp_path (test_unusable_places_are_refused_before_the_run would
    # make a temporary directory in /etc under it, as root)
    {
        "id": "check-path-accepts-all",
        "what": "check_path accepts every path",
        "file": "src/teleobs/_files.py",
        "old": "    text = os.fspath(raw)\n    here = where(flag, text)\n    if text == \"\":\n",
        "new": ("    text = os.fspath(raw)\n    return Path(os.path.realpath(text))\n"
                "    here = where(flag, text)\n    if text == \"\":\n"),
        "tests": ("tests/test_outputs.py::test_the_working_directory_and_its_parents_are_refused",
                  "tests/test_outputs.py::test_symbolic_links_are_refused"),
        "origin": "never lose (issue 11)",
    },
    # run_all's pool (the sweep's); fork_map's pool, added later, is not this one
    {
        "id": "pool-unblocked",
        "what": "the worker pool started without the signals blocked",
        "file": "src/teleobs/batch/jobs.py",
        "old": ("        with _signals.blocked():\n"
                "            pool = context.Pool(jobs, initializer=_start_worker, "
                "initargs=(reached,))\n"),
        "new": ("        if True:\n"
                "            pool = context.Pool(jobs, initializer=_start_worker, "
                "initargs=(reached,))\n"),
        "tests": ("tests/test_signals.py::test_a_signal_inside_pool_start_up_stops_every_worker",),
        "origin": "never lose (issue 11)",
    },
    # the initializer is today `_start_worker` (the shared progress array, then
    # `_signals.worker_defaults`; at issue 11 it was worker_defaults itself). Only the slow
    # test is named: without the initializer the workers keep SIGTERM blocked, and a pool
    # terminated at the end of a normal run (tests/batch/test_progress.py) may then wait for
    # a worker forever instead of failing
    {
        "id": "pool-no-initializer",
        "what": "the pool's workers started without their initializer",
        "file": "src/teleobs/batch/jobs.py",
        "old": ("            pool = context.Pool(jobs, initializer=_start_worker, "
                "initargs=(reached,))"),
        "new": "            pool = context.Pool(jobs)",
        "tests": ("tests/test_signals.py::test_workers_end_with_a_killed_parent",),
        "origin": "never lose (issue 11)",
    },
    {
        "id": "no-resource-check",
        "what": "check_resources disabled",
        "file": "src/teleobs/scenarios/io.py",
        "old": "    need = estimate_run(sc)\n    limit = sc.limits.max_samples\n",
        "new": "    return\n    need = estimate_run(sc)\n    limit = sc.limits.max_samples\n",
        "tests": ("tests/scenarios/test_limits.py::test_limits_max_samples_can_be_raised",
                  "tests/scenarios/test_limits.py::"
                  "test_a_run_needing_more_memory_than_the_machine_has_is_refused"),
        "origin": "never lose (issue 11)",
    },
    # -- figures (issue 13) and delay (issue 14) ---------------------------------------------
    {
        "id": "run-figure-empty",
        "what": "run_figure returns an empty figure",
        "file": "src/teleobs/report/runplot.py",
        "old": "    fig = _DRAW[which](run)\n",
        "new": "    fig = _plt().figure()\n",
        "tests": ("tests/report/test_runplot.py::test_paths_show_the_environment",
                  "tests/report/test_runplot.py::test_nicosia_theta_is_not_drawn_as_an_estimate",
                  "tests/report/test_runplot.py::test_a_diverged_run_is_drawn_to_its_end"),
        "origin": "figures (issue 13)",
    },
    {
        "id": "blank-frames",
        "what": "Scene.render returns blank frames",
        "file": "src/teleobs/report/animate.py",
        "old": "        return np.ascontiguousarray(rgba[..., :3])",
        "new": "        return np.full_like(np.ascontiguousarray(rgba[..., :3]), 255)",
        "tests": ("tests/report/test_animate.py::test_diverged_run_animates_to_its_end",
                  "tests/report/test_animate.py::test_urdf_frames_differ_from_planar"),
        "origin": "figures (issue 13)",
    },
    # the network is now one compiled plan (channel/network.py `plan`), not the Python heap
    # it was first written as: no packet is lost under either loss model
    {
        "id": "no-loss",
        "what": "the network channel never loses a packet",
        "file": "src/teleobs/channel/network.py",
        "old": "        if lost[k]:\n            continue\n",
        "new": "        lost[k] = False\n        if lost[k]:\n            continue\n",
        "tests": ("tests/channel/test_network.py::test_bernoulli_loss_rate",
                  "tests/channel/test_network.py::"
                  "test_gilbert_elliott_mean_loss_and_burst_length"),
        "origin": "delay (issue 14)",
    },
    # `_draw` returns only a diverged run's calm part, so adding those curves alone to the fit
    # may change nothing; this fits the limits to the whole diverged run (its blow-up too)
    {
        "id": "ylim-diverged",
        "what": "comparison_figure's y-limits fitted to the diverged run too",
        "file": "src/teleobs/report/figures.py",
        "old": "                (calm_only if _t_div(runs[0]) is not None else fit).extend(curves)",
        "new": "                fit.extend([*curves, _column(get, c)(runs[0])])",
        "tests": ("tests/report/test_figures.py::"
                  "test_y_limits_are_set_by_the_run_that_did_not_diverge",),
        "origin": "figures (issue 13)",
    },
    {
        "id": "energy-master-motion",
        "what": "the environment's energy from the master's motion, not the slave's",
        "file": "src/teleobs/metrics/__init__.py",
        "old": "    p_e = np.sum(traj.f_e * np.gradient(traj.z_s, t, axis=0), axis=1)",
        "new": "    p_e = np.sum(traj.f_e * np.gradient(traj.z_m, t, axis=0), axis=1)",
        "tests": ("tests/test_energy.py::test_the_spring_stores_what_the_slave_put_in",),
        "origin": "delay (issue 14)",
    },
    {
        "id": "swallowed-interrupt",
        "what": "commit moves the output in despite a swallowed interruption",
        "file": "src/teleobs/_files.py",
        "old": ("        _signals.check()  # an interruption that was swallowed on the way: "
                "nothing moves\n"),
        "new": "",
        "tests": ("tests/test_interrupt.py::"
                  "test_a_swallowed_interruption_moves_nothing_into_place",),
        "origin": "delay (issue 14)",
    },
    # -- compare (issue 15) ------------------------------------------------------------------
    {
        "id": "openloop-zero-estimate",
        "what": "openloop.run records f̂ = 0",
        "file": "src/teleobs/compare/openloop.py",
        "old": "        t_out[k], q_out[k], f_out[k], fh_out[k] = t, x.q, f_now, est.f",
        "new": "        t_out[k], q_out[k], f_out[k], fh_out[k] = t, x.q, f_now, 0.0 * est.f",
        "tests": ("tests/compare/test_openloop.py::"
                  "test_the_master_side_sees_the_same_step_with_its_own_sign",
                  "tests/compare/test_openloop.py::test_t50_is_the_analytic_value"),
        "origin": "compare (issue 15)",
    },
    {
        "id": "calibrate-no-bisection",
        "what": "calibrate returns the published factor without bisecting",
        "file": "src/teleobs/compare/tuning.py",
        "old": "    t = first = t50_at(start)\n    if abs(t - target) < tolerance:\n",
        "new": "    t = first = t50_at(start)\n    if True:\n",
        "tests": ("tests/compare/test_tuning.py::test_a_run_that_diverges_counts_as_too_fast",
                  "tests/compare/test_tuning.py::"
                  "test_a_factor_that_cannot_reach_the_target_is_reported",
                  "tests/compare/test_tuning.py::"
                  "test_the_eso_is_matched_to_50_ms_and_the_result_repeats"),
        "origin": "compare (issue 15)",
    },
    {
        "id": "intervals-on-zeros",
        "what": "the compare tables' intervals computed on zeros",
        "file": "src/teleobs/compare/study.py",
        "old": "    s = summarise([{\"x\": [v]} for v in values if math.isfinite(v)], \"x\")",
        "new": "    s = summarise([{\"x\": [0.0]} for v in values if math.isfinite(v)], \"x\")",
        "tests": ("tests/compare/test_study.py::"
                  "test_the_tables_do_not_depend_on_the_workers_and_hold_the_runs_numbers",),
        "origin": "compare (issue 15)",
    },
    {
        "id": "verdict-empty",
        "what": "the compare verdict is empty",
        "file": "src/teleobs/compare/page.py",
        "old": "    out: dict[str, list[str]] = {\"wins\": [], \"losses\": [], \"ties\": []}\n",
        "new": ("    out: dict[str, list[str]] = {\"wins\": [], \"losses\": [], \"ties\": []}\n"
                "    return out\n"),
        "tests": ("tests/compare/test_study.py::"
                  "test_the_verdict_names_the_best_rival_with_the_ratio",
                  "tests/compare/test_study.py::"
                  "test_unmatched_rows_are_not_ranked_at_matched_delay_and_drifting_ones_are_shown"),
        "origin": "compare (issue 15)",
    },
    # -- cluster (issue 17) ------------------------------------------------------------------
    {
        "id": "no-retries",
        "what": "a failed cluster task is not retried",
        "file": "src/teleobs/batch/cluster.py",
        "old": "                                      retries=RETRIES)",
        "new": "                                      retries=0)",
        "tests": ("tests/batch/test_cluster.py::"
                  "test_a_run_failing_on_every_try_on_a_cluster_is_recorded_with_its_error",),
        "origin": "cluster (issue 17)",
    },
    {
        "id": "no-key-token",
        "what": "task keys without the per-connection token",
        "file": "src/teleobs/batch/cluster.py",
        "old": "        return f\"{task_key(name, label)}-{self.token}\"",
        "new": "        return task_key(name, label)",
        "tests": ("tests/batch/test_cluster.py::test_keys_differ_between_connections_and_tasks",),
        "origin": "cluster (issue 17)",
    },
    # the per-task check in the worker (`_dask_worker.call`); `cluster._check`'s check at
    # connect has no test that a worker with other sources could reach
    {
        "id": "no-env-check",
        "what": "no environment check on the workers",
        "file": "src/teleobs/batch/_dask_worker.py",
        "old": "    if here != expected:\n",
        "new": "    if False:\n",
        "tests": ("tests/batch/test_cluster.py::"
                  "test_a_worker_with_another_environment_refuses_the_task",),
        "origin": "cluster (issue 17)",
    },
    {
        "id": "engine-unresolved",
        "what": "the engine not resolved in the submitting process",
        "file": "src/teleobs/batch/jobs.py",
        "old": "            seen[key] = (scenario_to_dict(sc), choose(sc, spec.engine).name)",
        "new": "            seen[key] = (scenario_to_dict(sc), spec.engine)",
        "tests": ("tests/batch/test_cluster.py::test_runs_carry_their_scenario_and_engine",),
        "origin": "cluster (issue 17)",
    },
    {
        "id": "no-failed-csv",
        "what": "no failed.csv written for a sweep's failed runs",
        "file": "src/teleobs/batch/sweep.py",
        "old": "        _record_failures(staging, todo, exc)\n",
        "new": "",
        "tests": ("tests/batch/test_cluster.py::"
                  "test_a_sweep_with_a_failed_run_keeps_the_rest_and_resumes",),
        "origin": "cluster (issue 17)",
    },
    # on a cluster (fork_map's Dask branch) results are taken as they arrive; only a study on
    # two workers sees them arrive out of order, so the kill is likely, not certain (the
    # in-process one-worker cluster of the fast tests runs them in order)
    {
        "id": "fork-map-unordered",
        "what": "fork_map on a cluster returns results out of order",
        "file": "src/teleobs/batch/jobs.py",
        "old": ("                ready[i] = result\n"
                "                while upto in ready:  # in order, as the process pool gives them\n"
                "                    take(ready.pop(upto))\n"
                "                    upto += 1\n"),
        "new": "                take(result)  # as they arrive\n",
        "tests": ("tests/batch/test_cluster.py::"
                  "test_the_studies_of_reproduce_give_the_pools_tables_on_a_local_cluster",),
        "origin": "cluster (issue 17)",
    },
    # a cancelled future (the scheduler lost) taken as a task's own failure: the sweep then
    # reports failed runs, not a lost scheduler
    {
        "id": "cancelled-not-lost",
        "what": "a cancelled task recorded as that run's failure, not as a lost cluster",
        "file": "src/teleobs/batch/cluster.py",
        "old": ("                if f.status not in (\"finished\", \"error\"):  "
                "# cancelled: by the scheduler\n"
                "                    raise self._lost(None)\n"),
        "new": ("                if f.status not in (\"finished\", \"error\"):  "
                "# cancelled: by the scheduler\n"
                "                    yield pending.pop(f.key), None, \"cancelled\"\n"
                "                    continue\n"),
        "tests": ("tests/batch/test_cluster.py::"
                  "test_a_task_the_scheduler_cancelled_is_a_lost_cluster",
                  "tests/batch/test_cluster.py::"
                  "test_a_lost_scheduler_is_one_line_and_the_sweep_resumes_on_the_pool"),
        "origin": "cluster (issue 17)",
    },
    {
        "id": "no-warm-up",
        "what": "no warm-up of the cluster's workers",
        "file": "src/teleobs/batch/cluster.py",
        "old": "    if not warm:\n        return {}\n",
        "new": "    if True:\n        return {}\n",
        "tests": ("tests/batch/test_cluster.py::"
                  "test_the_studies_of_reproduce_give_the_pools_tables_on_a_local_cluster",
                  "tests/batch/test_cluster.py::"
                  "test_a_remote_scheduler_gives_the_tables_of_the_process_pool"),
        "origin": "cluster (issue 17)",
    },
]
