"""Mutants of the kernels, observers, channel and laws (see tools/mutants.py)."""

MUTANTS = [
    # -- one-source (issue 12) ----------------------------------------------------------------
    {
        "id": "cov-ode-no-q",
        "what": "the covariance ODE without Q",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            val = (u + w) + Q[i, k]\n",
        "new": "            val = u + w\n",
        "tests": (
            "tests/observers/test_ekf_kernels.py::test_cov_derivative_is_f_p_plus_p_ft_plus_q",
            "tests/observers/test_ekf_kernels.py::test_the_eaob_step_equals_the_dense_oracle",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        # K R is zeroed where it is formed: P = A P − (A P) Hᵀ Kᵀ = A P Aᵀ, no K R Kᵀ
        "id": "joseph-no-krk",
        "what": "the Joseph form update without K R Kᵀ",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            K[i, n + d] = acc\n",
        "new": "            K[i, n + d] = 0.0\n",
        "tests": (
            "tests/observers/test_ekf_kernels.py::test_joseph_correct_and_nis_equal_the_oracle",
            "tests/observers/test_sqrt.py::test_the_array_update_is_the_joseph_update",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        # the EAOB's step (the paper's S = 1) of both sides with the master's sign +1
        "id": "slave-observer-master-sign",
        "what": "the slave observer given the master's force sign in the compiled loop",
        "file": "src/teleobs/simulation/compiled.py",
        "old": "h_obs, tau[s], y[s], signs[s], NQ,\n",
        "new": "h_obs, tau[s], y[s], signs[0], NQ,\n",
        "tests": (
            "tests/simulation/test_engines.py::test_golden_outputs_are_reproduced",
            "tests/simulation/test_engines.py::test_both_engines_agree",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        # the twin is the kernel's code on the kernel's own globals: no binding reaches it
        "id": "twin-binds-nothing",
        "what": "a Python twin that binds nothing",
        "file": "src/teleobs/_jit.py",
        "old": "        twin = types.FunctionType(fn.__code__, scope, fn.__name__, "
               "fn.__defaults__)\n",
        "new": "        twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__,\n"
               "                                  fn.__defaults__)\n",
        "tests": (
            "tests/test_jit.py::test_a_twin_binds_names_in_the_kernels_it_calls",
            "tests/controllers/test_laws.py",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        # `PinocchioArm.instance` hands out the same Pinocchio model and data to every user
        "id": "shared-pinocchio",
        "what": "a Pinocchio model and data shared by every user of the arm",
        "file": "src/teleobs/model/pinocchio_arm.py",
        "old": "        arm.model = self.model.copy()\n        arm.data = arm.model.createData()\n",
        "new": "        arm.model = self.model\n        arm.data = self.data\n",
        "tests": (
            "tests/model/test_pinocchio_arm.py::test_each_user_has_its_own_model_and_data",
            "tests/model/test_pinocchio_arm.py::test_instances_keep_their_own_theta",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "auto-always-reference",
        "what": "--engine auto always choosing the reference engine",
        "file": "src/teleobs/simulation/engines.py",
        "old": "        return next(e for e in ENGINES.values() if e.refuses(sc) is None)\n",
        "new": "        return ENGINES[\"reference\"]\n",
        "tests": (
            "tests/simulation/test_engines.py::"
            "test_auto_takes_the_fastest_engine_that_supports_the_scenario",
            "tests/observers/test_sqrt.py::"
            "test_the_compiled_loop_refuses_it_and_auto_runs_the_reference_engine",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        # "force limit": limits.max_force, the health check on the estimated forces (no
        # saturation of forces or torques exists in today's code)
        "id": "no-force-limit",
        "what": "no force limit (limits.max_force never counts as divergence)",
        "file": "src/teleobs/simulation/health.py",
        "old": "        if force > max_force:\n",
        "new": "        if force > np.inf:\n",
        "tests": (
            "tests/simulation/test_reliability.py::test_force_beyond_its_bound_is_divergence",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "y-m-from-slave",
        "what": "the master's measurement y recorded from the slave",
        "file": "src/teleobs/simulation/compiled.py",
        "old": "        _put(row, off, _YM, y_held[0])\n",
        "new": "        _put(row, off, _YM, y_held[1])\n",
        "tests": (
            "tests/simulation/test_engines.py::test_golden_outputs_are_reproduced",
            "tests/simulation/test_engines.py::test_both_engines_agree",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "master-integral-halved",
        "what": "the master's integral term halved",
        "file": "src/teleobs/controllers/master_force.py",
        "old": "        u[i] = u[i] + w[i]\n",
        "new": "        u[i] = u[i] + 0.5 * w[i]\n",
        "tests": (
            "tests/controllers/test_laws.py::test_master_law_is_eqs_11_and_13",
            "tests/simulation/test_engines.py::test_golden_outputs_are_reproduced",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "no-outliers",
        "what": "sensor outliers ignored",
        "file": "src/teleobs/plant/sensors.py",
        "old": "        if faulty and uniforms[1 + i] < p_out:\n",
        "new": "        if faulty and uniforms[1 + i] < 0.0:\n",
        "tests": (
            "tests/plant/test_sensor_faults.py::"
            "test_outliers_are_exactly_scale_sigma_off_in_either_direction",
            "tests/simulation/test_reliability.py::"
            "test_without_the_gate_outliers_spoil_the_force_estimate",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "nicosia-no-k1",
        "what": "the Nicosia observer without K1",
        "file": "src/teleobs/observers/nicosia.py",
        "old": "                    K[s, i] = p[n + i] + K[s, i]\n",
        "new": "                    K[s, i] = p[n + i]\n",
        "tests": (
            "tests/observers/test_nicosia.py::test_steady_state_is_the_fixed_point_of_eq_20",
            "tests/observers/test_nicosia.py::test_small_constant_force_recovered",
        ),
        "origin": "one-source (issue 12)",
    },
    {
        "id": "slave-no-ksd",
        "what": "the slave position law without K_sd",
        "file": "src/teleobs/controllers/slave_position.py",
        "old": "        a_s[i] = (a_m[i] + u[i]) + a_s[i]\n",
        "new": "        a_s[i] = a_m[i] + a_s[i]\n",
        "tests": (
            "tests/controllers/test_laws.py::test_slave_law_is_eqs_12_and_14",
            "tests/simulation/test_engines.py::test_golden_outputs_are_reproduced",
        ),
        "origin": "one-source (issue 12)",
    },
    # -- observers (issue 15) -----------------------------------------------------------------
    {
        "id": "chain-no-drift",
        "what": "the force chain's drift disabled",
        "file": "src/teleobs/observers/force_chain.py",
        "old": "    for j in range(order - 1):\n",
        "new": "    for j in range(0):\n",
        "tests": (
            "tests/observers/test_force_chain.py::"
            "test_the_discrete_form_propagates_the_chain_exactly",
            "tests/observers/test_force_chain.py::test_the_continuous_form_integrates_the_chain",
            "tests/observers/test_force_chain.py::"
            "test_a_second_order_chain_follows_a_ramp_without_lag",
        ),
        "origin": "observers (issue 15)",
    },
    {
        "id": "chain-noise-on-f",
        "what": "the chain's noise on f instead of the last derivative",
        "file": "src/teleobs/observers/force_chain.py",
        "old": "        Qx[np.ix_(idx[-1], idx[-1])] = Qf\n",
        "new": "        Qx[np.ix_(idx[0], idx[0])] = Qf\n",
        "tests": (
            "tests/observers/test_force_chain.py::"
            "test_expand_places_the_noise_on_the_last_derivative",
            "tests/observers/test_force_chain.py::test_the_continuous_form_integrates_the_chain",
        ),
        "origin": "observers (issue 15)",
    },
    {
        "id": "excitation-zeros",
        "what": "the streamed excitation returning zeros",
        "file": "src/teleobs/simulation/excitation.py",
        "old": "        _window_add(W, ring, k, A, 2 * n + m, dt)\n"
               "        out[k] = np.linalg.eigvalsh(0.5 * (W + W.T))[0]\n",
        "new": "        _window_add(W, ring, k, A, 2 * n + m, dt)\n"
               "        out[k] = 0.0\n",
        "tests": (
            "tests/simulation/test_excitation.py::"
            "test_the_streamed_closed_form_equals_the_columns_path",
            "tests/simulation/test_excitation.py::"
            "test_a_run_that_moves_excites_theta_and_one_at_rest_does_not",
        ),
        "origin": "observers (issue 15)",
    },
    {
        # Φ keeps the strict lower triangle only (the ½ diagonal term dropped)
        "id": "factor-no-half-diagonal",
        "what": "the factor derivative's half diagonal dropped",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            acc = 0.5 * S[i, j] * X[j, j]\n",
        "new": "            acc = 0.0\n",
        "tests": (
            "tests/observers/test_sqrt.py::"
            "test_the_factors_derivative_gives_pdot_and_stays_lower_triangular",
            "tests/observers/test_sqrt.py::test_the_square_root_form_is_the_standard_filter",
        ),
        "origin": "observers (issue 15)",
    },
    {
        "id": "array-update-no-s",
        "what": "the array update not writing S",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            S[i, j] = pre[n + i, n + j]\n",
        "new": "            S[i, j] = S[i, j]\n",
        "tests": (
            "tests/observers/test_sqrt.py::test_the_array_update_is_the_joseph_update",
            "tests/observers/test_sqrt.py::test_the_square_root_form_is_the_standard_filter",
        ),
        "origin": "observers (issue 15)",
    },
    {
        # the update's correction P −= K Pxyᵀ halved
        "id": "ukf-update-halved",
        "what": "the UKF update's covariance correction halved",
        "file": "src/teleobs/observers/ukf_kernels.py",
        "old": "            P[i, k] -= acc\n",
        "new": "            P[i, k] -= 0.5 * acc\n",
        "tests": (
            "tests/observers/test_ukf.py::"
            "test_the_unscented_update_is_the_kalman_update_for_a_linear_measurement",
        ),
        "origin": "observers (issue 15)",
    },
    {
        "id": "ukf-no-phi-scaling",
        "what": "the noise scaling to φ dropped in the unscented EAOB",
        "file": "src/teleobs/observers/ukf_kernels.py",
        "old": "        return math.exp(-x[i] - 0.5 * P[i, i])\n",
        "new": "        return 1.0\n",
        "tests": (
            "tests/observers/test_ukf.py::"
            "test_the_parameters_noise_is_carried_to_phi_at_the_estimate",
        ),
        "origin": "observers (issue 15)",
    },
    # -- force law (issue 16): project_box ----------------------------------------------------
    {
        # only the held states are put on their bounds: x = x0 elsewhere
        "id": "box-no-p-move",
        "what": "the θ̂ projection without the P-weighted move",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            x[i] = x0[i] + acc\n",
        "new": "            x[i] = x0[i]\n",
        "tests": (
            "tests/observers/test_theta_bound.py::"
            "test_one_bound_moves_the_correlated_states_by_the_gain",
            "tests/observers/test_theta_bound.py::"
            "test_the_projection_is_the_nearest_point_of_the_box",
            "tests/observers/test_theta_bound.py::test_the_step_keeps_theta_in_its_box",
        ),
        "origin": "force law (issue 16)",
    },
    {
        "id": "box-single-pass",
        "what": "a single pass of the projection's active-set loop",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "    for _ in range(4 * p + 4):\n",
        "new": "    for _ in range(1):\n",
        "tests": (
            "tests/observers/test_theta_bound.py::"
            "test_the_projection_is_the_nearest_point_of_the_box",
        ),
        "origin": "force law (issue 16)",
    },
    {
        "id": "box-no-upper",
        "what": "the projection never detecting an upper bound crossed",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "                elif x[i0 + j] > hi[j]:\n",
        "new": "                elif x[i0 + j] > np.inf:\n",
        "tests": (
            "tests/observers/test_theta_bound.py::"
            "test_one_bound_moves_the_correlated_states_by_the_gain",
            "tests/observers/test_theta_bound.py::"
            "test_the_projection_is_the_nearest_point_of_the_box",
            "tests/observers/test_theta_bound.py::test_the_step_keeps_theta_in_its_box",
        ),
        "origin": "force law (issue 16)",
    },
    {
        "id": "box-never-release",
        "what": "the projection never releasing a bound",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "            held[wj] = 0.0\n",
        "new": "            break\n",
        "tests": (
            "tests/observers/test_theta_bound.py::"
            "test_the_projection_is_the_nearest_point_of_the_box",
        ),
        "origin": "force law (issue 16)",
    },
    {
        "id": "box-returns-at-once",
        "what": "project_box returning at once (no projection)",
        "file": "src/teleobs/observers/ekf_kernels.py",
        "old": "    p = lo.shape[0]\n    for i in range(nx):\n        x0[i] = x[i]\n",
        "new": "    return 0\n    p = lo.shape[0]\n    for i in range(nx):\n        x0[i] = x[i]\n",
        "tests": (
            "tests/observers/test_theta_bound.py::"
            "test_the_projection_is_the_nearest_point_of_the_box",
            "tests/observers/test_theta_bound.py::"
            "test_one_bound_moves_the_correlated_states_by_the_gain",
            "tests/observers/test_theta_bound.py::test_the_step_keeps_theta_in_its_box",
        ),
        "origin": "force law (issue 16)",
    },
    # -- delay (issue 14): channel ------------------------------------------------------------
    {
        # the slave's returned wave w_s = u_s − √(2/b) τ_s with √(1/b): F·v ≠ ½(u² − w²)
        # (√(2b) would be invisible at b = 1)
        "id": "wave-return-factor",
        "what": "the wave variables' returned-wave factor wrong",
        "file": "src/teleobs/channel/coupling.py",
        "old": "math.sqrt(2.0 / b[i]) * tau[i]",
        "new": "math.sqrt(1.0 / b[i]) * tau[i]",
        "tests": (
            "tests/channel/test_coupling.py::"
            "test_wave_channel_energy_is_the_wave_energy_in_flight_at_constant_delay",
            "tests/channel/test_coupling.py::test_zero_fill_keeps_the_wave_channel_passive",
        ),
        "origin": "delay (issue 14)",
    },
    {
        # the master's impedance-type damper F_m = τ_rx + α v̂_m with its sign flipped
        "id": "tdpa-damper-sign",
        "what": "the TDPA damper's sign flipped",
        "file": "src/teleobs/channel/coupling.py",
        "old": "                    effort[i] = effort[i] + alpha * v[i]\n",
        "new": "                    effort[i] = effort[i] - alpha * v[i]\n",
        "tests": (
            "tests/channel/test_coupling.py::"
            "test_a_passivity_controller_step_dissipates_exactly_the_deficit",
            "tests/channel/test_coupling.py::test_tdpa_observed_energies_never_go_below_zero",
        ),
        "origin": "delay (issue 14)",
    },
    {
        "id": "network-arrival-test",
        "what": "the network plan's arrival test (< t − eps for <= t + eps)",
        "file": "src/teleobs/channel/network.py",
        "old": "        while j < n and t_arrive[order[j]] <= t + eps:\n",
        "new": "        while j < n and t_arrive[order[j]] < t - eps:\n",
        "tests": (
            "tests/channel/test_network.py::test_a_constant_delay_is_whole_samples",
            "tests/channel/test_network.py::test_missing_policies",
            "tests/channel/test_network.py::test_the_plan_is_the_heap_of_packets_in_flight",
        ),
        "origin": "delay (issue 14)",
    },
]
