approach_planner:
  ros__parameters:
    distance: 0.14                # m, approach distance (the report: 5.5 in), 0.02..0.5
    step: 0.005                   # m of fingertip motion per step, 0.001..0.02
