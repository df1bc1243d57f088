# The one table of result codes of the grasp planner (MoveIt's MoveItErrorCodes style).
# grasp_nodes/core/errors.py ResultCode mirrors these constants; a test holds the two equal.
# 1 is success; -1..-9 end a whole request; -20..-54 say why one stage gave up one way of
# holding one contact candidate (StageRejection.code); -99 is an internal error.
# Exit statuses of the command line: 0 SUCCESS, 2 INVALID_SCENE/INVALID_ROBOT/INVALID_REQUEST,
# 3 STAGE_UNAVAILABLE/INTERNAL, 130 CANCELED, 1 every other code.
int32 SUCCESS=1
int32 PLANNING_FAILED=-1  # the request ran: every candidate was rejected
int32 INVALID_SCENE=-2  # a scene (or its mesh) that cannot be used
int32 INVALID_ROBOT=-3  # a robot description that cannot be loaded
int32 INVALID_REQUEST=-4  # an unknown object, bad numbers, out-of-range indices
int32 TIMED_OUT=-6  # the request's time budget ran out
int32 STAGE_UNAVAILABLE=-7  # a stage of the graph did not answer or is not there
int32 CANCELED=-8  # the goal was cancelled
int32 NO_CONTACTS=-20  # contacts: no stable fingertip contacts
int32 HELD_LIKE_FAILED=-30  # wrist: held like candidates whose ways kept failing (left until the others were tried)
int32 NO_IK=-31  # wrist: the arm cannot put the wrist there within its joint limits
int32 OUT_OF_REACH=-32  # wrist: the wrist centre lies outside the arm's workspace
int32 NO_HAND_IK=-33  # wrist: a finger cannot reach its contact from this palm pose
int32 PRUNED=-34  # wrist: the object reaches past the fingertips towards the palm (3.1)
int32 HAND_HITS_OBSTACLE=-35  # wrist: the palm of the ideal grasp sits inside another object
int32 STILL_COLLIDING=-36  # wrist: the push-out of eq. 3.12 did not free the hand and arm
int32 TIPS_OFF=-37  # wrist: the fingertips are off their contacts after the IK polish
int32 FINAL_COLLISION=-38  # wrist: the final configuration touches something
int32 JOINT_LIMITS=-39  # wrist: the final configuration is outside the joint limits
int32 STILL_ON_OBSTACLE=-40  # wrist: eq. 3.12 did not free the hand and arm, which still touch another object
int32 NO_DIRECTION=-41  # approach: no clear approach direction
int32 APPROACH_NO_IK=-42  # approach: no IK for a step of the approach
int32 APPROACH_TOUCHES=-43  # approach: a fingertip touches the target early
int32 APPROACH_COLLIDES=-44  # approach: a point between steps collides
int32 FINGER_CANNOT_OPEN=-45  # approach: a finger cannot open wide enough to pass the target
int32 PATH_START=-51  # path: the start configuration cannot be used
int32 PATH_GOAL=-52  # path: the goal configuration cannot be used
int32 PATH_NOT_CONNECTED=-53  # path: start and goal are not joined through free C-space
int32 PATH_VERIFICATION=-54  # path: a piece of the path collides and could not be repaired
int32 INTERNAL=-99  # a bug, or a numerical failure on one candidate's geometry

int32 val
