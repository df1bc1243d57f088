wrist_feasibility:
  ros__parameters:
    stiffness: 2.5                # joint stiffness factor of eq. 3.12, 0.1..1000
    max_iterations: 60            # push-out iterations before giving up, 1..10000
    stall_window: 12              # give up once the deepest penetration fell < 10 % over this many iterations (after 20; 0: off), 0..10000
    adjust_rounds: 2              # grasp-plane adjustments (report 3.4), 0..10
