# Parameters of the contact_synthesizer node (ROS 2 parameter file; `grasp node` loads it).
# The scene comes from `--scene`.
contact_synthesizer:
  ros__parameters:
    max_candidates: 24            # candidates returned per request, 1..200
    per_family: 4                 # representative planes of a family (the report: 4 to 8), 2..12
    nearly_parallel_deg: 20.0     # force lines within this of their best fit: focus at infinity, 0..45
    nominal_depth: 0.015          # m, grasp plane this far in from the approach end, 0..0.1
