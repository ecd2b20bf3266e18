# `neon synth generate configs/synth/push_varied.yaml --out data/push_varied --workers 2`
# The variations benchmarks/synthetic_gain.py uses (held-out evaluation draws new values from them).
name: push_varied
seed: 2
control_mode: arms_only
fps: 10
image_size: 128
cameras: [ego_view]
tasks:
  - task: push
    episodes: 100
variations:
  object_color_jitter: 0.1
  workspace_shift: [0.02, 0.03]
  distractors: [0, 2]
  table_colors: [[0.55, 0.42, 0.3], [0.3, 0.3, 0.35], [0.62, 0.62, 0.58], [0.35, 0.45, 0.35]]
  light_intensity: [0.7, 1.3]
  camera_tilt_deg: 2.0
keep_failures: false
max_attempts: 5
episodes_per_part: 10
settle_steps: 3
