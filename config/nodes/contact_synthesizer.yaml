# Parameters of the contact_synthesizer node (ROS 2 parameter file layout).
contact_synthesizer:
  ros__parameters:
    scene: config/scenes/default.yaml
    max_candidates: 24            # candidates returned per request, 1..200
    per_family: 6                 # representative planes of a family (the report: 4 to 8)
    nearly_parallel_deg: 20.0     # force lines within this of their best fit: focus at infinity, 0..45
    nominal_depth: 0.015          # m, grasp plane this far in from the approach end of the offset range, 0..0.1
