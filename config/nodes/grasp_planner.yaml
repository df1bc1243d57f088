grasp_planner:
  ros__parameters:
    default_budget: 30.0          # s, time budget of a request that gives none, 0.1..600
    stage_timeout: 20.0           # s, longest wait for one stage call, 0.1..600
    max_in_flight: 3              # requests planned at once, 1..16 (read at start)
