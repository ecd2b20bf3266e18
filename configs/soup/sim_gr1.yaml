# Our sim's G1 push demos + the GR00T-Dreams GR-1 sample, as one arms_only G1 dataset.
#   neon sim record ... / python -c "from lerobot_policy_neon.sim.record import record_expert; ..."
#   neon groot import ../shared/datasets/gr1_pick_n_place_groot_v2 outputs/gr1_v3
#   neon soup build configs/soup/sim_gr1.yaml --out outputs/soup_sim_gr1
# Roots are relative to this file's folder.
name: sim_gr1
repo_id: neon/soup_sim_gr1
control_mode: arms_only
fps: 10
image_size: 128
camera: ego_view
seed: 0
sources:
  - name: sim_push
    root: ../../outputs/sim_push
    camera: observation.images.ego_view
    weight: 1.0
  - name: gr1
    root: ../../outputs/gr1_v3
    camera: observation.images.ego_view
    weight: 1.0
    # GR-1 names its 44 columns by group only (left_arm.0-6, ...). This maps the first four joints of
    # each arm, assuming GR-1's shoulder pitch, roll, yaw, elbow order; the sample does not document
    # joint order, signs or zero offsets, so verify them (and add scale/offset) before real training.
    # Wrists, waist and locomotion have no declared counterpart: they are invalid in action_mask.
    map:
      kLeftShoulderPitch.q: left_arm.0
      kLeftShoulderRoll.q: left_arm.1
      kLeftShoulderYaw.q: left_arm.2
      kLeftElbow.q: left_arm.3
      kRightShoulderPitch.q: right_arm.0
      kRightShoulderRoll.q: right_arm.1
      kRightShoulderYaw.q: right_arm.2
      kRightElbow.q: right_arm.3
