# A real rig's experiment: trials come from your robots (capreq import-trials), not the simulator.
# Copy this file, rename the agent types and tasks to yours, and keep what the loop needs:
#   import -> learn -> plan -> view   (docs/rig.md walks through it, with `capreq run` too).
# Left out on purpose: the simulator's fields (perception_range_m of each agent type, a task's kind,
# the `sim:` section). The simulate stage keeps the imported trials and the execute stage is skipped;
# a command that would simulate names the fields it misses.
experiment: rig_template
seed: 0
data_dir: data

# The agent types, in the column order of every team (a team id "0-2-1" is 0 scouts, 2 carriers,
# 1 lifter). speed_mps and energy_per_m are travel data for the plan: travel time = distance /
# speed_mps, energy = distance * energy_per_m. manipulation says what the plan's report shows.
agent_types:
  - name: scout        # a drone: sees far, lifts nothing
    speed_mps: 1.5
    energy_per_m: 0.4
  - name: carrier      # a wheeled robot with a light arm
    speed_mps: 0.5
    energy_per_m: 1.0
    manipulation: light
  - name: lifter       # a tracked robot with a heavy arm
    speed_mps: 0.3
    energy_per_m: 1.8
    manipulation: heavy

# The tasks, in the column order of the requirements. threshold_s: a trial succeeds when the team
# finished within it. allowed_types and required_any say which teams a task admits (an imported
# trial of another team is an error naming its row).
tasks:
  - name: survey
    threshold_s: 120
  - name: fetch_light
    threshold_s: 200
    allowed_types: [carrier, lifter]
  - name: fetch_heavy
    threshold_s: 300
    allowed_types: [lifter]

# The teams your trials may hold: at most 2 of each type, at most 3 robots in all.
sampling:
  max_per_type: 2
  max_team_size: 3

# A team is valid when at least 4 of 5 trials succeed (k_of_n at 0.8, as in the paper).
labeling:
  rule: k_of_n
  min_probability: 0.8

# The sparsity prior: which agent types may hold each capability, which capabilities each task may
# need. A capability nobody holds is a config error; a task missing here may need every capability.
learning:
  capabilities: [P, ML, MH]      # perception, light and heavy manipulation
  capability_mask:
    P: [scout, carrier, lifter]
    ML: [carrier, lifter]
    MH: [lifter]
  requirement_mask:
    survey: [P]
    fetch_light: [ML]
    fetch_heavy: [MH]
  alpha_b: 1.0
  alpha_a: 0.1

# The plan: where the tasks are (metres in a square area), the fleet you have, one robot's energy
# budget and the objective's weights (C_d energy, C_t time). Time at a task = its threshold_s.
allocation:
  area_m: 40
  depot: [20.0, 0.0]
  task_locations:
    survey: [8.0, 30.0]
    fetch_light: [30.0, 24.0]
    fetch_heavy: [20.0, 12.0]
  fleet: {scout: 2, carrier: 2, lifter: 2}
  max_team_size: 3
  energy_weight: 1.0
  time_weight: 1.0
  energy_limit: 150.0
  solver: highs
  formulation: strong
  time_limit_s: 30
