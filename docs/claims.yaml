# Every headline number of README.md and docs/RESULTS.md -> the committed JSON that holds it and how
# it is computed. tests/test_claims.py evaluates each `expr` on its JSON (bound to `j`; the helpers
# are listed in that test), checks that the text it gives appears in the claim's headline row, and
# that every decimal number and percentage of that row's result cell is one of its claims' texts.
# So a number changed by hand in a document, or a JSON that no longer says it, fails the test.
#
#   row:  how the row's first cell begins, in each `docs` file's headline table
#   json: the evidence, written by the command in the row (never transcribed): a JSON, or a log
#         (`j` is then its text, read with find(pattern, j))
#   numbers: [{expr: Python giving the text as the row prints it}, ...]
claims:
  - row: "Meta-World in-distribution, 3 training seeds, rerun from nothing"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/in_distribution_cpu_seeds.json
    numbers:
      - expr: "f'AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} % (s.d. {pct(sd(success(j, \"AMPLIFY\")))})'"
      - expr: "f'BC {pct(mean(success(j, \"BC\")))} % (s.d. {pct(sd(success(j, \"BC\")))})'"
      - expr: "f'{mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
      - expr: "f'p = {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"p\"]:.2f}'"
      - expr: "f'floor {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"floor\"]:.2f}'"
      - expr: "f'expert {pct(j[\"expert\"][\"mean_success\"])} %'"
      - expr: "f'{j[\"runs\"][0][\"episodes\"]} rollouts per run'"

  - row: "Meta-World in-distribution under AVDC's 825 rollouts"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/in_distribution_cpu_825.json
    numbers:
      - expr: "f'AMPLIFY {pct(run(j, \"amplify\"))} % (± {pct([r for r in j[\"runs\"] if r[\"name\"] == \"amplify\"][0][\"mean_stderr\"])})'"
      - expr: "f'BC {pct(run(j, \"bc\"))} % (± {pct([r for r in j[\"runs\"] if r[\"name\"] == \"bc\"][0][\"mean_stderr\"])})'"
      - expr: "f'expert {pct(j[\"expert\"][\"mean_success\"])} %'"
      - expr: "f'+{100 * (run(j, \"amplify\") - run(j, \"bc\")):.1f} points, {run(j, \"amplify\") / run(j, \"bc\"):.2f}×'"
      - expr: "f'{j[\"eval\"][\"seeds\"]} seeds'"

  - row: "Meta-World few-shot, k = 2, 3 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/few_shot_cpu_seeds.json
    numbers:
      - expr: "f'AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} % (s.d. {pct(sd(success(j, \"AMPLIFY\")))})'"
      - expr: "f'BC {pct(mean(success(j, \"BC\")))} % (s.d. {pct(sd(success(j, \"BC\")))})'"
      - expr: "f'{mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
      - expr: "f'p = {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"p\"]:.2f}'"
      - expr: "f'floor {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"floor\"]:.2f}'"
      - expr: "f'expert {pct(j[\"expert\"][\"mean_success\"])} %'"
      - expr: "f'{j[\"runs\"][0][\"episodes\"]} rollouts per run'"

  - row: "Meta-World few-shot, k = 5"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/few_shot_k5_cpu_seeds.json
    numbers:
      - expr: "f'AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} % (s.d. {pct(sd(success(j, \"AMPLIFY\")))})'"
      - expr: "f'BC {pct(mean(success(j, \"BC\")))} % (s.d. {pct(sd(success(j, \"BC\")))})'"
      - expr: "f'{mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
      - expr: "f'p = {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"p\"]:.2f}'"
      - expr: "f'floor {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"floor\"]:.2f}'"

  - row: "Meta-World zero-shot, 10 held-out tasks, 20 and 39 training tasks"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/zero_shot_many_cpu_points_20_39.json
    numbers:
      - expr: "f'AMPLIFY {pct(run(j, \"amplify_20\"))} / {pct(run(j, \"amplify_39\"))} %'"
      - expr: "f'BC at 39 {pct(run(j, \"bc_39\"))} %'"
      - expr: "f'expert {pct(j[\"expert\"][\"mean_success\"])} %'"

  - row: "Meta-World zero-shot with inverse models trained on play data"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/zero_shot_play_cpu.json
    numbers:
      - expr: "f'AMPLIFY {pct(mean([run(j, \"amplify_play\"), run(j, \"amplify_play_s1\")]))} %'"
      - expr: "f'(2 runs, s.d. {pct(sd([run(j, \"amplify_play\"), run(j, \"amplify_play_s1\")]))})'"
      - expr: "f'BC {pct(max(run(j, \"bc_play\"), run(j, \"bc_play_s1\")), 0)} %'"
      - expr: "f'{pct(run(j, \"amplify_39\"))} / {pct(run(j, \"bc_39\"))} %'"

  - row: "Meta-World video scaling"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_scaling_cpu.json
    numbers:
      - expr: "' / '.join(f'{pct(r[\"success\"])}' for r in j['rows'][:1]) + ' % (BC, 0 videos) / ' + ' / '.join(pct(r['success']) for r in j['rows'][1:]) + ' %'"

  - row: "LIBERO `libero_object` in-distribution, the paper's 10 init states"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/libero_object_in_distribution_10_paired.json
    numbers:
      - expr: "f'AMPLIFY {j[\"all\"][\"first\"]} %, BC {j[\"all\"][\"second\"]} %'"
      - expr: "f'of {j[\"all\"][\"starts\"]} starts (paired sign test p = {j[\"all\"][\"sign_test_p\"]:.4f})'"

  - row: "LIBERO `libero_object` zero-shot, 3 held-out objects"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/libero_object_zero_shot_10_cpu_seeds.json
    numbers:
      - expr: "f'AMPLIFY {pct(run(j, \"amplify_s0\"))} and {pct(run(j, \"amplify_s1\"))} %'"
      - expr: "f'(mean {pct(mean(success(j, \"AMPLIFY\")))} %)'"
      - expr: "f'BC {pct(run(j, \"bc_s0\"), 0)} and {pct(run(j, \"bc_s1\"))} %'"
      - expr: "f'expert {round(j[\"expert\"][\"mean_success\"] * j[\"expert\"][\"episodes\"])} of {j[\"expert\"][\"episodes\"]}'"

  - row: "Video testbed: true motion tokens beat text only by ≥ 1 dB"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_testbed_ddpm100_24.json
    numbers:
      - expr: "f'{pm(j[\"minus_text_only\"][\"true_tokens\"][\"psnr\"])} dB (DDPM-100)'"
  - row: "Video testbed: true motion tokens beat text only by ≥ 1 dB"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_testbed_ddim10.json
    numbers:
      - expr: "f'{pm(j[\"minus_text_only\"][\"true_tokens\"][\"psnr\"])} (DDIM-10)'"
  - row: "Video testbed: true motion tokens beat text only by ≥ 1 dB"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_testbed_warp_ddim10.json
    numbers:
      - expr: "f'`geometry warp` adds {pm(j[\"minus_versus\"][\"true_tokens\"][\"psnr\"])} (DDIM-10)'"

  - row: "Video testbed: tokens planned by a forward model trained on more action-free video"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_premise_ddim10.json
    numbers:
      - expr: "f'{pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_own\"][\"psnr\"])} dB against'"
      - expr: "f'{pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])} against the main'"
      - expr: "f'never saw (seed 0), {pm(j[\"unseen_tasks\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])}'"
  - row: "Video testbed: tokens planned by a forward model trained on more action-free video"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_premise_ddim10_s1.json
    numbers:
      - expr: "f'seed 1 alike, {pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_own\"][\"psnr\"])} and {pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])}'"
  - row: "Video testbed: tokens planned by a forward model trained on more action-free video"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_premise_ddpm100_24_s1.json
    numbers:
      - expr: "f'seed 1 {pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_own\"][\"psnr\"])} and {pm(j[\"testbed_clips\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])}'"
      - expr: "f'unseen tasks {pm(j[\"unseen_tasks\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])}'"
  - row: "Video testbed: tokens planned by a forward model trained on more action-free video"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/video_premise_ddpm100_24.json
    numbers:
      - expr: "f'seed 0 {pm(j[\"unseen_tasks\"][\"predicted_by_many\"][\"minus_main\"][\"psnr\"])})'"

  - row: "The main job shows video"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_eval_video_val.json
    numbers:
      - expr: "f'video + predicted tokens {j[\"predicted_tokens\"][\"psnr\"]:.2f} dB / {j[\"predicted_tokens\"][\"ssim\"]:.3f} SSIM'"
      - expr: "f'copying the first frame {j[\"copy_first_frame\"][\"psnr\"]:.2f} / {j[\"copy_first_frame\"][\"ssim\"]:.3f}'"
      - expr: "f'text only {j[\"text_only\"][\"psnr\"]:.2f} / {j[\"text_only\"][\"ssim\"]:.3f}'"
  - row: "main job, video"
    docs: [README.md]
    json: docs/benchmarks/main_job_eval_video_val.json
    numbers:
      - expr: "f'video + predicted tokens {j[\"predicted_tokens\"][\"psnr\"]:.2f} dB vs copying the first frame {j[\"copy_first_frame\"][\"psnr\"]:.2f}'"

  - row: "Meta-World in-distribution and few-shot k = 2 demos, 3 seeds each"
    docs: [README.md]
    json: docs/benchmarks/in_distribution_cpu_seeds.json
    numbers:
      - expr: "f'in-distribution AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} %, BC {pct(mean(success(j, \"BC\")))} %: {mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
  - row: "Meta-World in-distribution and few-shot k = 2 demos, 3 seeds each"
    docs: [README.md]
    json: docs/benchmarks/few_shot_cpu_seeds.json
    numbers:
      - expr: "f'k = 2 AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} %, BC {pct(mean(success(j, \"BC\")))} %: {mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
      - expr: "f'p = {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"p\"]:.2f} each'"
  - row: "Meta-World few-shot, k = 5 demos, 3 seeds"
    docs: [README.md]
    json: docs/benchmarks/few_shot_k5_cpu_seeds.json
    numbers:
      - expr: "f'AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} %, BC {pct(mean(success(j, \"BC\")))} %: {mean(success(j, \"AMPLIFY\")) / mean(success(j, \"BC\")):.2f}×'"
      - expr: "f'p = {permutation_test(success(j, \"AMPLIFY\"), success(j, \"BC\"))[\"p\"]:.2f}'"
  - row: "LIBERO `libero_object`, the paper's 10 init states"
    docs: [README.md]
    json: docs/benchmarks/libero_object_in_distribution_10_paired.json
    numbers:
      - expr: "f'in-distribution AMPLIFY {j[\"all\"][\"first\"]} %, BC {j[\"all\"][\"second\"]} %'"
  - row: "LIBERO `libero_object`, the paper's 10 init states"
    docs: [README.md]
    json: docs/benchmarks/libero_object_zero_shot_10_cpu_seeds.json
    numbers:
      - expr: "f'zero-shot AMPLIFY {pct(mean(success(j, \"AMPLIFY\")))} % (2 seeds), BC {pct(mean(success(j, \"BC\")))} %'"
  - row: "video testbed: true motion tokens over text only"
    docs: [README.md]
    json: docs/benchmarks/video_testbed_ddpm100_24.json
    numbers:
      - expr: "f'{pm(j[\"minus_text_only\"][\"true_tokens\"][\"psnr\"])} dB (DDPM-100)'"
  - row: "video testbed: true motion tokens over text only"
    docs: [README.md]
    json: docs/benchmarks/video_testbed_ddim10.json
    numbers:
      - expr: "f'{pm(j[\"minus_text_only\"][\"true_tokens\"][\"psnr\"])} (DDIM-10)'"
  - row: "LIBERO's instructions"
    docs: [README.md, docs/RESULTS.md]
    json: docs/benchmarks/libero_instructions.json
    numbers:
      - expr: "f'{j[\"instructions_differ\"]} of {j[\"tasks\"]} tasks'"

  - row: "The test suite passes on a fresh clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/ci_run_c7ce1a9.log
    numbers:
      - expr: "find('([0-9]+) passed', j) + ' passed, 0 deselected'"
      - expr: "'in ' + str(round(float(find('passed, [0-9]+ warnings in ([0-9.]+)s', j)))) + ' s'"

  - row: "The main job on a fresh 2-core clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_fresh_clone/5bc3071_run1.json
    numbers:
      - expr: "f'{round(j[\"wall_with_setup_s\"]) // 60} min {round(j[\"wall_with_setup_s\"]) % 60} s and'"
      - expr: "f'ran at {j[\"forward_train_cpu_s_per_step\"]:.3f},'"
      - expr: "f'{j[\"forward_moving\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"forward_moving\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC in each'"
      - expr: "f'(tokenizer {j[\"tokenizer_moving_delta_auc\"]:.3f}, zero motion {j[\"forward_moving\"][\"zero_motion\"][\"delta_auc\"]:.3f})'"
      - expr: "j['decode']"
      - expr: "f'{round(j[\"stages\"][\"stages\"][\"eval_video\"][\"seconds\"])} s →'"
  - row: "The main job on a fresh 2-core clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_fresh_clone/5bc3071_run2.json
    numbers:
      - expr: "f'and {round(j[\"wall_with_setup_s\"]) // 60} min {round(j[\"wall_with_setup_s\"]) % 60} s (5bc3071)'"
      - expr: "f' {j[\"forward_train_cpu_s_per_step\"]:.3f} and'"
      - expr: "f'{j[\"forward_moving\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"forward_moving\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC in each'"
  - row: "The main job on a fresh 2-core clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_fresh_clone/3f5237e_run1.json
    numbers:
      - expr: "f'{round(j[\"wall_with_setup_s\"]) // 60} min {round(j[\"wall_with_setup_s\"]) % 60} s (3f5237e) with set-up'"
      - expr: "f'and {j[\"forward_train_cpu_s_per_step\"]:.3f} CPU s a step'"
      - expr: "f'{j[\"forward_moving\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"forward_moving\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC in each'"
      - expr: "f'{round(j[\"stages\"][\"stages\"][\"eval_video\"][\"seconds\"])} s'"
      - expr: "f'against {round(j[\"stages\"][\"stages\"][\"train_forward\"][\"seconds\"])} + {round(j[\"stages\"][\"stages\"][\"train_regressor\"][\"seconds\"])} s in turn'"
  - row: "The main job on a fresh 2-core clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_fresh_clone/c789781_run1.json
    numbers:
      - expr: "f'side by side {round(j[\"wall_with_setup_s\"]) // 60} min {round(j[\"wall_with_setup_s\"]) % 60} s (c789781)'"
      - expr: "f'stage {round(j[\"stages\"][\"stages\"][\"train_forward_regressor\"][\"seconds\"])} s and'"
      - expr: "f'{j[\"forward_moving\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"forward_moving\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC in each'"
  - row: "The main job on a fresh 2-core clone"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_fresh_clone/541f61e_run1.json
    numbers:
      - expr: "f'and {round(j[\"wall_with_setup_s\"]) // 60} min {round(j[\"wall_with_setup_s\"]) % 60} s (541f61e)'"
      - expr: "f'and {round(j[\"stages\"][\"stages\"][\"train_forward_regressor\"][\"seconds\"])} s against'"
      - expr: "f'{j[\"forward_moving\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"forward_moving\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC in each'"

  - row: "The paper's model sizes"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/param_counts.json
    numbers:
      - expr: "f'tokenizer {j[\"tokenizer\"][\"total\"] / 1e6:.1f}M (paper {j[\"tokenizer\"][\"published\"] / 1e6:.0f}M)'"
      - expr: "f'forward model {j[\"forward\"][\"total\"] / 1e6:.1f}M ({j[\"forward\"][\"published\"] / 1e6:.0f}M)'"
      - expr: "f'inverse model {j[\"inverse\"][\"compared\"] / 1e6:.1f}M without its frozen image encoder ({j[\"inverse\"][\"published\"] / 1e6:.0f}M)'"
      - expr: "f'video model {j[\"video_avdc\"][\"total\"] / 1e6:.2f}M (AVDC\\'s UnetMW {j[\"video_avdc\"][\"published\"] / 1e6:.2f}M)'"
  - row: "The main job's forward model over 5 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_plan_decoding/seed0_val_expected_moving.json
    numbers:
      - expr: "f'seed 0 {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs regression {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f}'"
      - expr: "f') {j[\"moving_points\"][\"amplify_argmax\"][\"delta_auc\"]:.3f} /'"
      - expr: "j['decode']"
      - expr: "f'seed 0 {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}, {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}'"
      - expr: "'interval spans zero' if j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0] < 0 < j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1] else 'interval excludes zero'"
      - expr: "f'{round(100 * j[\"paired_moving\"][\"amplify_minus_regression\"][\"level\"])} % bootstrap interval'"
  - row: "The main job's forward model over 5 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_plan_decoding/seed1_val_expected_moving.json
    numbers:
      - expr: "f'seed 1 {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f}'"
      - expr: "f'/ {j[\"moving_points\"][\"amplify_argmax\"][\"delta_auc\"]:.3f} /'"
      - expr: "j['decode']"
      - expr: "f'seed 1 {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}, {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}'"
      - expr: "'interval spans zero' if j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0] < 0 < j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1] else 'interval excludes zero'"
  - row: "The main job's forward model over 5 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_plan_decoding/seed2_val_expected_moving.json
    numbers:
      - expr: "f'seed 2 {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f},'"
      - expr: "f'/ {j[\"moving_points\"][\"amplify_argmax\"][\"delta_auc\"]:.3f}'"
      - expr: "j['decode']"
      - expr: "f'seed 2 {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}, {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}'"
      - expr: "'interval spans zero' if j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0] < 0 < j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1] else 'interval excludes zero'"
  - row: "The main job's forward model over 5 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_plan_decoding/seed3_val_expected_moving.json
    numbers:
      - expr: "f'seed 3 {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f}'"
      - expr: "f'/ {j[\"moving_points\"][\"amplify_argmax\"][\"delta_auc\"]:.3f} /'"
      - expr: "j['decode']"
      - expr: "f'seed 3 {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}, {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}'"
      - expr: "'interval spans zero' if j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0] < 0 < j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1] else 'interval excludes zero'"
  - row: "The main job's forward model over 5 training seeds"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/main_job_plan_decoding/seed4_val_expected_moving.json
    numbers:
      - expr: "f'seed 4 {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC'"
      - expr: "f'/ {j[\"moving_points\"][\"amplify_argmax\"][\"delta_auc\"]:.3f};'"
      - expr: "j['decode']"
      - expr: "f'seed 4 {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}, {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}'"
      - expr: "'interval spans zero' if j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0] < 0 < j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1] else 'interval excludes zero'"

  - row: "The world model at the experiments scale, rebuilt from nothing"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/experiments_world_model/eval_forward_val.json
    numbers:
      - expr: "f'greedy plans {j[\"moving_points\"][\"amplify\"][\"delta_auc\"]:.3f} vs regression {j[\"moving_points\"][\"regression\"][\"delta_auc\"]:.3f} ΔAUC (zero motion {j[\"moving_points\"][\"zero_motion\"][\"delta_auc\"]:.3f})'"
      - expr: "f'paired over the {j[\"paired_moving\"][\"amplify_minus_regression\"][\"units\"]} held-out episodes {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"difference\"], 3)}'"
      - expr: "f'{round(100 * j[\"paired_moving\"][\"amplify_minus_regression\"][\"level\"])} % interval {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][0], 3)} to {signed(j[\"paired_moving\"][\"amplify_minus_regression\"][\"interval\"][1], 3)}, ahead on {j[\"paired_moving\"][\"amplify_minus_regression\"][\"ahead\"]} of {j[\"paired_moving\"][\"amplify_minus_regression\"][\"units\"]}'"
      - expr: "f'{j[\"windows\"]:,} held-out windows'"
  - row: "The world model at the experiments scale, rebuilt from nothing"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/experiments_world_model/eval_tokenizer_val.json
    numbers:
      - expr: "f'the tokenizer {j[\"moving_points\"][\"reconstruction\"][\"delta_auc\"]:.3f}'"

  - row: "LIBERO's scripted expert from each task's init states 0–9"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/libero_expert_success_spatial_inits0-9.json
    numbers:
      - expr: "f'`{j[\"suite\"]}` {sum(e[\"success\"] for r in j[\"tasks\"].values() for e in r[\"episodes\"])} of {sum(len(r[\"episodes\"]) for r in j[\"tasks\"].values())}'"
      - expr: "f'(each task ≥ {round(10 * min(r[\"success_rate\"] for r in j[\"tasks\"].values()))} of 10)'"
  - row: "LIBERO's scripted expert from each task's init states 0–9"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/libero_expert_success_goal_tasks6_8_inits0-9.json
    numbers:
      - expr: "f'`{j[\"suite\"]}`\\'s two object tasks {sum(e[\"success\"] for r in j[\"tasks\"].values() for e in r[\"episodes\"])} of {sum(len(r[\"episodes\"]) for r in j[\"tasks\"].values())}'"
  - row: "LIBERO's scripted expert from each task's init states 0–9"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/libero_object_in_distribution_10_expert.json
    numbers:
      - expr: "f'`{j[\"suite\"]}` {round(j[\"mean_success\"] * j[\"episodes\"])} of {j[\"episodes\"]}'"

  - row: "KV-cached sampling, `paper` forward model, batch 32"
    docs: [docs/RESULTS.md]
    json: docs/benchmarks/bench_forward.json
    numbers:
      - expr: "f'{[s for s in j[\"sampling\"] if s[\"preset\"] == \"paper\" and s[\"batch\"] == 32][0][\"full_over_kv\"]:.1f}× faster than full recomputation'"
      - expr: "'identical plans' if all([s[\"same_plans\"] for s in j[\"sampling\"]]) else 'plans differ'"
      - expr: "f'{[s for s in j[\"sampling\"] if s[\"preset\"] == \"paper\" and s[\"batch\"] == 1][0][\"full_over_kv\"]:.1f}× at batch 1'"
