wrist_feasibility:
  ros__parameters:
    stiffness: 2.5                # joint stiffness factor of eq. 3.12, 0.1..1000
    max_iterations: 60            # push-out iterations before giving up, 1..10000
    adjust_rounds: 2              # grasp-plane adjustments (report 3.4), 0..10
