world_model:
  ros__parameters: {}
