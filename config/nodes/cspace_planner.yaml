cspace_planner:
  ros__parameters:
    seed_spacing: 10              # seeds every r cells, 1..64 (read at configure)
    growth_radius: 8              # growth threshold g, 1..64 (read at configure)
