# The outcome of one "plan grasp for object X" (latched on /grasp/result and in every bag).
int32 error_code                 # a grasp_msgs/ResultCode constant: 1 SUCCESS, -1 PLANNING_FAILED, -4 INVALID_REQUEST, -6 TIMED_OUT, ...
string message
string stage                     # the failing stage: contacts | wrist | approach | path ("" on success)
string scene
string object_id
string[] stage_names             # contacts, wrist, approach, path, total
float64[] stage_times            # s
ContactCandidate contacts        # face mapping, grasp plane, focus point, contact regions
StageRejection[] rejections
float64 friction                 # the scene's Coulomb friction coefficient
