# Five fingertips in one process, each with its own frames:
#   ros2 run fingertip_sim fingertip_hand thumb index middle ring little --ros-args --params-file config/hand.yaml
# (installed as share/fingertip_sim/config/hand.yaml; launch/hand_one_process.launch.xml runs the same). `/**`
# sets every finger; a finger's own section (its full name) sets it alone. Every finger steps on one thread
# and clock: rate, real_time_factor and thread_priority must be equal for all (fingertip_hand refuses to
# start otherwise).
/**:
  ros__parameters:
    rate: 1000
    wrench_rate: 1000
    model:
      tier: bundle             # the per-node tier light enough for five at 1 kHz on two cores (bench/HAND.md)
/thumb/fingertip_node:
  ros__parameters: {frame_id: thumb_loadcell, plate_frame_id: thumb_plate, fingertip_frame_id: thumb_base}
/index/fingertip_node:
  ros__parameters: {frame_id: index_loadcell, plate_frame_id: index_plate, fingertip_frame_id: index_base}
/middle/fingertip_node:
  ros__parameters: {frame_id: middle_loadcell, plate_frame_id: middle_plate, fingertip_frame_id: middle_base}
/ring/fingertip_node:
  ros__parameters: {frame_id: ring_loadcell, plate_frame_id: ring_plate, fingertip_frame_id: ring_base}
/little/fingertip_node:
  ros__parameters: {frame_id: little_loadcell, plate_frame_id: little_plate, fingertip_frame_id: little_base}
