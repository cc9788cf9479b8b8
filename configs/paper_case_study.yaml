# The paper's case study (Fu et al., Sec. VI) on capreq's own 2-D simulator.
# Agent types: Table I. Tasks: Table II. Teams of at most four; the relevant-type rules give
# 125 / 14 / 10 / 4 / 91 teams, of which 20 / 14 / 10 / 4 / 25 are sampled and run five times.
# Thresholds are calibrated for this simulator by `capreq calibrate configs/paper_case_study.yaml`:
# every team of every task run 2 x 5 times on seeds independent of the experiment's, thresholds picked
# where the learned model fits the labels (whole space and random samples of 20/14/10/4/25) and both
# halves of the calibration trials agree (see docs/trials.md). Physics below are data:
# range 1.5 m sees a ~2x wider swath than 1 m (a 6 s sensor dwell at 0.25 m/s), largebot 2 picks a
# light block in 20 s, largebot 3 in 45 s (and is the only one to lift heavy blocks).
experiment: paper_case_study
seed: 7
data_dir: data

agent_types:
  - name: smallbot_1
    speed_mps: 0.25
    perception_range_m: 1.0
    perception_dwell_s: 6.0
    manipulation: none
    footprint_m: 0.15
    energy_per_m: 0.6
  - name: smallbot_2
    speed_mps: 0.25
    perception_range_m: 1.5
    perception_dwell_s: 6.0
    manipulation: none
    footprint_m: 0.15
    energy_per_m: 0.7
  - name: largebot_1
    speed_mps: 0.25
    perception_range_m: 1.0
    perception_dwell_s: 6.0
    manipulation: none
    footprint_m: 0.25
    energy_per_m: 1.0
  - name: largebot_2
    speed_mps: 0.25
    perception_range_m: 1.0
    perception_dwell_s: 6.0
    manipulation: light
    pick_time_s: {light: 20.0}
    pick_success: 0.97
    pick_time_noise: 0.1
    footprint_m: 0.25
    energy_per_m: 1.2
  - name: largebot_3
    speed_mps: 0.25
    perception_range_m: 1.5
    perception_dwell_s: 6.0
    manipulation: heavy
    pick_time_s: {light: 45.0, heavy: 45.0}
    pick_success: 0.97
    pick_time_noise: 0.1
    footprint_m: 0.25
    energy_per_m: 1.5

tasks:
  - name: explore
    kind: explore
    threshold_s: 50
    n_samples: 20
  - name: pick_light
    kind: pick_light
    threshold_s: 83
    allowed_types: [largebot_2, largebot_3]
    n_samples: 14
  - name: pick_mixed
    kind: pick_mixed
    threshold_s: 87.5
    allowed_types: [largebot_2, largebot_3]
    required_any: [[largebot_3]]
    n_samples: 10
  - name: pick_heavy
    kind: pick_heavy
    threshold_s: 157
    allowed_types: [largebot_3]
    n_samples: 4
  - name: find_and_pick
    kind: find_and_pick
    threshold_s: 134
    required_any: [[largebot_2, largebot_3]]
    n_samples: 25

sampling:
  max_per_type: 4
  max_team_size: 4

sim:
  trials: 5
  region_m: 6.0
  dt_s: 0.5
  time_cap_s: 600
  log_traces: true
  workers: 2

labeling:
  rule: k_of_n
  min_probability: 0.8
  sequential: none  # the paper's scheme: every sampled team gets all sim.trials trials

learning:
  capabilities: [P, ML, MH, P2, ML2]
  capability_mask:
    P: [smallbot_1, smallbot_2, largebot_1, largebot_2, largebot_3]
    ML: [largebot_2, largebot_3]
    MH: [largebot_3]
    P2: [smallbot_1, smallbot_2, largebot_1, largebot_2, largebot_3]
    ML2: [largebot_2, largebot_3]
  requirement_mask:
    explore: [P]
    pick_light: [ML]
    pick_mixed: [ML, MH]
    pick_heavy: [MH]
    find_and_pick: [P2, ML2]
  alpha_b: 1.0
  # The paper suggests alpha_a = 0.25 alpha_b. With five tasks the b term weighs alpha_b / 5 per task,
  # so 0.25 on min(a) pulls the ML row to uniform (lb2 = lb3) at the cost of 3 of 14 pick-light errors
  # on this simulator's data; 0.1 keeps every positive capability positive and fits the labels.
  alpha_a: 0.1

runner:
  kind: threads   # the sweep's own worker processes; other runners: docs/pipeline.md
  workers: 2

# Allocation: the paper's 30 x 30 m outdoor area. Travel time = distance / speed_mps,
# energy = distance * energy_per_m, time at a task = its threshold_s. C_d = energy_weight, C_t = time_weight.
allocation:
  area_m: 30
  depot: [15.0, 0.0]
  task_locations:
    explore: [4.0, 24.0]
    pick_light: [26.0, 22.0]
    pick_mixed: [24.0, 8.0]
    pick_heavy: [10.0, 10.0]
    find_and_pick: [16.0, 27.0]
  fleet: 4                # agents per type (paper: four of each)
  max_team_size: 4
  energy_weight: 3.0      # C_d (3: the paper's agent set comes out, see docs/allocation.md)
  time_weight: 1.0        # C_t
  energy_limit: 150.0     # one agent's battery
  energy_model: agent     # exact per-agent energy; "type" is the paper's printed row
  solver: highs
  formulation: strong     # makespan sweep + exact windows; "arc" one tightened MILP; "paper" the baseline
  time_limit_s: 60
